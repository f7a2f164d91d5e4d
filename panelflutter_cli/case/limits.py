"""Limits on the work a case may ask for (durations, controller samples)."""

#: Longest simulated time [s] of any time integration (lco.t_end, simulation.duration): at the
#: measured 0.4 s of wall time per simulated second (16 modes, LQR/EKF at 10 kHz) about a minute.
MAX_DURATION_S = 100.0
#: Most controller samples of one closed-loop run (simulation.duration x control.sample_rate_hz):
#: the stored time histories then stay below about 1 GB.
MAX_CONTROL_SAMPLES = 2_000_000
