"""Vibration belts: Cues.haptic -> per-motor duty schedules (CSV/JSON) and PWM/carrier WAVs, with
the motor physics (ERM kick, response time, minimum pulse) applied."""
