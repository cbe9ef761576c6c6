"""A session of several presets shared by live and scripted renders: slots (one preset each), the
mixer that cross-fades between them, and the conductor that applies remote actions and safety cues.

Modules: ``slots`` (Slot, build_slots, prompts, session_presets), ``mixer`` (Handoff, Mixer, the
timing constants, percentiles), ``conductor`` (Conductor). Dependency direction: ``sonify.session``
-> ``sonify.pipeline``, ``sonify.audio``, ``sonify.remote``, the contracts; within it, conductor
-> mixer -> slots. It imports neither ``sonify.render`` nor ``sonify.live``, which import it.
"""
