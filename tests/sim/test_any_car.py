"""The controller out of the box on cars it was not developed on (default settings): every
activation's overshoot, the slip RMS, the ESC's accuracy, steady cornering and the launch."""

from pathlib import Path

import numpy as np
import pytest

import wheelslip as ws
from wheelslip.setup.config import scenario_config
from wheelslip.sim.metrics import compute_metrics

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _run(car, scenario, controller="mpc-esc"):
    cfg = ws.load_config(EXAMPLES / car)
    sc = ws.get_scenario(scenario)
    res = ws.simulate(sc, controller=controller, config=cfg)
    return res, compute_metrics(res, scenario_config(cfg, sc))


@pytest.mark.parametrize("car", ["light_car.toml", "heavy_car.toml"])
@pytest.mark.parametrize("scenario", ["paper-tuning-manoeuvre", "paper-braking-mu-drop"])
def test_every_activation_starts_controlled_and_tracks(car, scenario):
    _, m = _run(car, scenario)
    assert not m["lost_control"]
    # the tuning manoeuvre's launch, flips and returns are all judged; the braking is one event
    assert len(m["overshoot_onsets_pp"]) >= (3 if scenario == "paper-tuning-manoeuvre" else 1)
    assert m["overshoot_onset_pp"] <= 2.0
    assert 100 * m["slip_rms_error"] <= 0.5


def test_the_esc_finds_the_heavy_cars_optimum_in_the_cycles():
    _, m = _run("heavy_car.toml", "paper-esc-cycles")
    assert not m["lost_control"] and m["overshoot_onset_pp"] <= 2.0
    assert 100 * m["slip_rms_error"] <= 0.5
    assert 100 * m["esc_event_end_error_max"] <= 0.15


def test_a_power_limited_car_hands_back_and_the_cycles_flip():
    """The light car's 35 kW run out below its grip at speed: control hands back there (the
    slip below the reference is the motor's limit, not a tracking error) and the cycles,
    scaled to its top speed, flip between drive and regen."""
    res, m = _run("light_car.toml", "paper-esc-cycles")
    assert 100 * m["slip_rms_error"] <= 0.5 and m["overshoot_onset_pp"] <= 2.0
    req = res["torque_request"]
    assert np.count_nonzero(np.diff(np.sign(req)) != 0) >= 10


@pytest.mark.parametrize("car", ["light_car.toml", "heavy_car.toml"])
def test_steady_cornering_inside_the_grip_is_left_alone(car):
    res, m = _run(car, "step-steer")
    assert float(np.min(res["ctrl_stability_scale"])) == 1.0
    assert not m["lost_control"]


@pytest.mark.parametrize("controller", ["mpc-esc", "pid-smc"])
def test_the_heavy_car_launches_onto_the_reference(controller):
    res, m = _run("heavy_car.toml", "launch", controller)
    assert not m["lost_control"]
    a = np.flatnonzero(res["torque_request"] > 0.0)[0]  # from the driver's first request
    k = 0.5 * (res["kappa_RL"] + res["kappa_RR"])
    on = res["ctrl_active"][a:] > 0.5
    reached = np.flatnonzero(on & (k[a:] >= 0.9 * res["kappa_ref"][a:]))
    assert reached.size and reached[0] * res.dt <= 0.3


def test_a_soft_tired_car_follows_its_reference_through_every_flip():
    """900 kg, 400 N m, a tire 0.6 times as stiff (optimum ~7.5 %): the flips between drive and
    regen need ~8 % of slip built in the other direction. The MPC previews the reference ramp the
    supervisor plans: measured 0.45 pp slip RMS in the cycles, 0.56 without the preview."""
    rms = {}
    for preview in (True, False):
        c = ws.load_config(overrides={"vehicle": {"body": {"mass": 900.0},
                                                  "motor": {"torque_max": 400.0}},
                                      "tire": {"LKX": 0.6},
                                      "controller": {"mpc": {"reference_preview": preview}}})
        res = ws.simulate("paper-esc-cycles", controller="mpc-esc", config=c)
        m = compute_metrics(res, scenario_config(c, ws.get_scenario("paper-esc-cycles")))
        assert not m["lost_control"] and m["overshoot_onset_pp"] <= 2.0
        rms[preview] = 100 * m["slip_rms_error"]
    assert rms[True] <= 0.5
    assert rms[True] < rms[False] - 0.05
