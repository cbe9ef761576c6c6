"""Psychophysics: ``sonify stimuli`` turns a trial table into one calibrated WAV + JSON sidecar per trial.

The modules, in the order a trial passes through them:

- :mod:`~sonify.experiments.trials`: the trial table (one CSV row per stimulus), parsed and
  checked; the trial-list maker (``sonify trials make``);
- :mod:`~sonify.experiments.batteries`: the shipped tables (``--battery NAME``);
- :mod:`~sonify.experiments.levels`: headphone calibration (dB SPL at 0 dBFS) and the SPL ceiling;
- :mod:`~sonify.experiments.prepare`: a trial checked against its preset: level, cell, spec hash;
- :mod:`~sonify.experiments.scenes`: the stimulus as a timeline of DepthGrids (an object or a
  belt pattern built as a scene, or the trial's own input);
- :mod:`~sonify.experiments.rendering`: one trial through a pre-rolled engine, ramps, checks, files;
- :mod:`~sonify.experiments.pictures`: the per-trial PNG and the batch's contact sheet;
- :mod:`~sonify.experiments.manifest`: ``manifest.csv``, and which trials are already done;
- :mod:`~sonify.experiments.methods`: ``methods.json``/``methods.md``, what a methods section needs;
- :mod:`~sonify.experiments.export`: conditions files for PsychoPy and jsPsych (``trials export``);
- :mod:`~sonify.experiments.batch`: the batch (check all, render what is missing, in parallel).

Stimuli go through the same encoder and AudioEngine as the walker's sound; nothing is normalised.
"""
