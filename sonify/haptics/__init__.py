"""Vibration belts: Cues.haptic -> per-motor duty schedules (CSV/JSON) and PWM/carrier WAVs, with
the motor physics (ERM kick, response time, minimum pulse) applied.

params (BeltParams, the ``[belt]`` table), renderer (BeltRenderer: HapticFrames -> schedule),
schedule (BeltSchedule and its CSV, JSON and WAV files)."""
