"""The estimate follows an optimum that moves with speed (``speed_slope_rate``).

Over an acceleration from 20 to 60 m/s the downforce and the load transfer move the optimal slip,
and the rear tires' rolling radius moves the slip the ECU measures; an estimate with one value
for all speeds lags that drift by the ESC's time constant. With a slope over speed, learned from
the steps taken near the optimum, each event ends where its own optimum is. Without sensor noise
the lag is what is left, so the comparison is deterministic.
"""

from __future__ import annotations

import numpy as np

from .esc_runs import CYCLES, run_mpc_esc

QUIET = {"accel_noise": 0.0, "wheel_speed_noise": 0.0}


def _late_end_errors(rate: float) -> np.ndarray:
    """|event-end error| from the 5th event to the last complete one (the run ends 3 s into the
    last braking event), in the ECU's slip (pp), grip 0.9, no sensor noise."""
    _, m = run_mpc_esc(CYCLES, {"controller": {"esc": {"speed_slope_rate": rate}},
                                "road": {"mu": 0.9}, "vehicle": {"sensors": QUIET}})
    return 100.0 * np.abs(np.array(m["esc_event_end_errors"][4:-1]))


def test_a_slope_over_speed_removes_the_lag_behind_the_moving_optimum():
    flat = _late_end_errors(0.0)
    sloped = _late_end_errors(0.1)
    # measured 0.089: braking ends -0.09 (normalised gain 0.6, dither 16 % of the estimate);
    # about 0.06 of it is an offset seen with any dither size or frequency (the estimate sits
    # 0.05-0.07 pp above the truth in signed slip in both directions at this grip: not yet
    # explained), which the braking slope's rise towards low speed partly offsets
    assert flat.max() > 0.07
    assert sloped.max() < 0.065  # measured 0.051
