"""The optimal-slip estimate is a slip as the ECU measures it, and is judged in those terms.

The ECU computes slip from wheel speeds with one radius (``model.load_radius = false``) and the
free front wheels as the ground speed; on the default car that reads the rear's rolling radius
under load and the fronts' rolling-resistance slip as slip. The bias belongs to the sensor, not
the controller: a loop that tracks the ECU's slip to any reference leaves the true slip the same
distance away. The radius model by load and speed (on by default) removes most of it.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from wheelslip.setup.config import load_config
from wheelslip.sim.esc_truth import slip_measurement_bias
from wheelslip.sim.metrics import compute_metrics
from wheelslip.sim.runner import simulate

CYCLES = "paper-esc-cycles"


FIXED_RADIUS = {"model": {"load_radius": False}}


def _fixed_reference_bias(kappa: float, controller: dict | None = None) -> tuple[float, float]:
    """Mean ECU slip minus reference, and mean ECU minus true slip, over 11-13 s of the first
    traction event with the fixed-reference MPC at ``kappa`` (one fixed radius unless
    ``controller`` says otherwise)."""
    c = {**FIXED_RADIUS, **(controller or {}), "supervisor": {"kappa_fixed": kappa}}
    cfg = load_config(overrides={"controller": c})
    res = simulate(CYCLES, controller="mpc", config=cfg, duration=13.0)
    w = res.t >= 11.0
    assert np.all(res["ctrl_active"][w] > 0.5)
    return (float(np.mean(res["ctrl_kappa_est"][w]) - kappa),
            float(np.mean(slip_measurement_bias(res)[w])))


def test_the_slip_bias_is_the_sensors_whatever_the_reference():
    track_a, bias_a = _fixed_reference_bias(0.035)
    track_b, bias_b = _fixed_reference_bias(0.050)
    assert abs(track_a) < 5e-4 and abs(track_b) < 5e-4  # the MPC tracks what the ECU measures
    assert 0.001 < bias_a < 0.0025  # ... which reads 0.1-0.25 pp above the true rear slip
    assert abs(bias_a - bias_b) < 2e-4  # ... by the same amount at either reference
    # the ECU's radius by load and speed: its slip within 0.1 pp of the true one
    track, bias = _fixed_reference_bias(0.035, {"model": {"load_radius": True}})
    assert abs(track) < 5e-4 and abs(bias) < 0.001 < bias_a


def test_event_errors_are_the_raw_ones_less_the_measured_bias():
    cfg = load_config(overrides={"controller": FIXED_RADIUS})
    m = compute_metrics(simulate(CYCLES, controller="mpc-esc", config=cfg, duration=50.0), cfg)
    raw = np.array(m["esc_event_end_errors_raw"])
    bias = np.array(m["esc_event_slip_bias"])
    err = np.array(m["esc_event_end_errors"])
    assert err == pytest.approx(raw - bias, abs=2e-6)
    traction = bias > 0.0005  # the traction events; in braking the estimate is a magnitude
    assert traction[0] and not traction[1]  # ... and the bias has the other sign
    assert np.all(raw[traction] > 0.0009)  # off the tire's optimum by the sensor's bias
    assert np.all(np.abs(err[2:]) <= 0.001)  # on the optimum the ECU can see, from event 3
    assert m["esc_event_end_error_max"] == pytest.approx(np.abs(err[4:]).max(), abs=2e-6)


def test_a_radius_far_from_the_tires_is_warned_about():
    cfg = load_config(overrides={"vehicle": {"sensors": {"wheel_radius": 0.30}}})
    with pytest.warns(UserWarning, match=r"wheel_radius = 0.3 m is -7.\d % off"):
        simulate(CYCLES, controller="none", config=cfg, duration=0.1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        simulate(CYCLES, controller="none", config=load_config(), duration=0.1)
