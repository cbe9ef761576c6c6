"""Inputs: what a render or a session listens to, as a :class:`~sonify.inputs.timeline.Timeline`
of DepthGrids (scenes, grid files, stereo recordings) or a live stereo source.

Modules: ``timeline`` (timelines of scenes and grids), ``grid_stream`` (a grid sequence file read
block by block, validated once), ``stereo_input`` (opening a stereo input
and running its front end), ``frontend`` (the preset's front end and its calibration),
``live_source`` (a stereo source paced for ``sonify live``), ``fusion_input`` (``--depth``/``--range``:
a second depth source matched by time and fused into the stereo grids), ``open`` (one INPUT argument
to a timeline). Dependency direction: ``sonify.inputs`` -> ``sonify.pipeline`` and the contracts; this
package is where ``sonify.stereo`` is imported. Nothing here imports ``sonify.render`` or
``sonify.session``.
"""
