"""The dither grows with the estimate on tires with a high optimal slip (``amplitude_ratio``).

The force peak's width scales with the optimal slip, so a fixed 0.5 % dither gives such a tire a
weak gradient: its estimate climbs from the 3 % start for several events. With the ratio the
dither is 8 % of the estimate (never below 0.5 %) and the first event ends near the optimum.
"""

from __future__ import annotations

import numpy as np

from wheelslip.scenarios import get_scenario
from wheelslip.sim.config import load_config, scenario_config
from wheelslip.sim.metrics import compute_metrics
from wheelslip.sim.runner import simulate

CYCLES = "paper-esc-cycles"
SOFT = {"LKX": 0.5}  #: optimal slip about 8.4 %


def _end_errors(ratio: float) -> np.ndarray:
    """Event-end errors in the ECU's slip (pp) with ``amplitude_ratio`` on the soft tire."""
    cfg = load_config(overrides={"controller": {"esc": {"amplitude_ratio": ratio}},
                                 "tire": SOFT})
    res = simulate(CYCLES, controller="mpc-esc", config=cfg)
    m = compute_metrics(res, scenario_config(cfg, get_scenario(CYCLES)))
    dither = res["kappa_ref"] - np.where(res["kappa_ref"] >= 0, 1.0, -1.0) * res["ctrl_kappa_hat"]
    on = res["ctrl_esc_enabled"] > 0.5
    if ratio > 0.0:  # the dither is the ratio's share of an estimate above 6.25 %
        assert np.abs(dither[on]).max() > 1.2 * 0.005
    return 100.0 * np.array(m["esc_event_end_errors"])


def test_a_dither_that_grows_with_the_estimate_converges_in_the_first_event():
    fixed = _end_errors(0.0)
    ratio = _end_errors(0.08)
    assert abs(ratio[0]) < 0.1  # measured -0.02 pp
    assert abs(fixed[0]) > 0.15  # measured -0.19 pp: still climbing
    assert np.abs(ratio[4:]).max() < 0.15  # and it settles as well (measured 0.11)
