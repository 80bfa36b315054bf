"""The optimal-slip estimator's accuracy targets on the full plant (default noise seed, the
ECU's slip).

``paper-esc-cycles``: from the 5th event on every event ends within 0.1 pp of its own optimum,
on the default tire and on tires whose optimum is far from 4.4 %. The tuning manoeuvre
(grip 0.6 -> 0.4 -> 0.6 in 14 s, about 4 s of adaptation at grip 0.6): ``kappa_hat_final``
within 0.25 pp of the true optimum. The normalised gradient is what lets a soft tire (optimum
7-8 % from a 3 % start) get there in that time: with the plain gain LKX 0.6 ended 1.1 pp low.
"""

from __future__ import annotations

import numpy as np
import pytest

from .esc_runs import CYCLES, TUNING, run_mpc_esc

TIRES = {
    "default": {},
    "LKX 0.5": {"tire": {"LKX": 0.5}},  # optimum 8.4 %
    "LKX 0.6": {"tire": {"LKX": 0.6}},  # 7.1 %
    "LKX 1.6": {"tire": {"LKX": 1.6}},  # 2.8 %
    # more grip (5.4 %): the gate fires when grip returns at 7 s, and with a 1 s reject_hold the
    # estimate froze until the steering (tuning -0.21 pp, -0.25 on other seeds); 0.5 s: +0.05
    "LMUX 1.2": {"tire": {"LMUX": 1.2}},
}


@pytest.mark.parametrize("tire", TIRES)
def test_cycles_end_every_event_from_the_fifth_within_a_tenth(tire):
    _, m = run_mpc_esc(CYCLES, TIRES[tire])
    late = 100.0 * np.abs(np.array(m["esc_event_end_errors"][4:]))
    assert late.size >= 4
    assert late.max() < 0.1  # measured 0.028, 0.085, 0.057, 0.047 pp


@pytest.mark.parametrize("tire", TIRES)
def test_tuning_manoeuvre_ends_within_a_quarter(tire):
    _, m = run_mpc_esc(TUNING, TIRES[tire])
    assert abs(m["kappa_hat_final"] - m["kappa_opt_true"]) < 0.0025  # measured +0.05..+0.15 pp
