"""Traction and braking keep their own optimal-slip estimates once each has learned.

The two directions' optima differ in the slip the ECU measures (the tire's asymmetry and the
wheel-speed bias, which changes sign with the load transfer). One shared estimate is pulled to
each direction's optimum in turn and starts every event off by that difference; with
``coupling_time`` a direction follows the other only until it has adapted that long itself.
"""

from __future__ import annotations

import numpy as np
import pytest

from .esc_runs import CYCLES, run_mpc_esc

SHARED = {"direction_coupling": 1.0, "coupling_time": 0.0}  #: one estimate, as the paper
#: one value for all speeds: the slope over speed extrapolates each event's start from its end
#: speed, which would mix a second mechanism into the start errors measured here
FLAT = {"speed_slope_rate": 0.0}


#: one fixed ECU radius: the wheel-speed bias that changes sign with the load transfer in full
#: (with the radius by load and speed the directions differ less: the shared estimate's start
#: errors have a median of 0.14 pp on the default tire)
FIXED_RADIUS = {"load_radius": False}


def _start_errors(esc: dict, tire: dict) -> np.ndarray:
    """|estimate - optimum as measured| over the first 0.5 s of every adapting event (pp)."""
    _, m = run_mpc_esc(CYCLES, {"controller": {"esc": esc, "model": FIXED_RADIUS}, "tire": tire})
    return 100.0 * np.abs(np.array(m["esc_event_start_errors"]))


@pytest.mark.parametrize("tire", [{}, {"LKX": 0.6}])
def test_each_direction_starts_where_it_ended(tire):
    own = _start_errors(FLAT, tire)
    shared = _start_errors({**SHARED, **FLAT}, tire)
    assert len(own) == len(shared) >= 8
    # the first traction event learns for both; the first braking event starts from its result
    assert own[1] < 0.4 and shared[1] < 0.4
    # from the third event on each direction resumes its own estimate, where the shared one
    # starts every event off by the directions' difference (measured: 0.02 against 0.23-0.27)
    assert own[2:].max() < 0.2
    assert np.median(shared[2:]) > 3.0 * np.median(own[2:])
    assert np.median(shared[2:]) > 0.15
