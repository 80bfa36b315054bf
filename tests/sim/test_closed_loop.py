"""Closed-loop figures on the full plant: the paper's claims as assertions."""

import numpy as np
import pytest

from wheelslip.reproduce import operating_spread
from wheelslip.setup.config import load_config
from wheelslip.sim.metrics import compute_metrics
from wheelslip.sim.runner import simulate


@pytest.fixture(scope="module")
def cfg():
    return load_config()


def test_mpc_tracks_the_braking_slip_through_a_friction_drop(cfg):
    res = simulate("paper-braking-mu-drop", controller="mpc", config=cfg)
    m = compute_metrics(res, cfg)
    assert m["slip_rms_error"] < 0.005  # < 0.5 pp over the whole braking
    assert m["overshoot_mu_change_pp"] < 4.0
    assert np.all(np.isfinite(res["motor_torque_cmd"]))
    free = compute_metrics(simulate("paper-braking-mu-drop", controller="none", config=cfg), cfg)
    assert free["time_wheel_locked_s"] > 3.0 and m["time_wheel_locked_s"] == 0.0
    assert m["slip_energy_J"] < 0.1 * free["slip_energy_J"]  # locking wastes the energy
    assert m["regen_energy_J"] > free["regen_energy_J"]


def test_mpc_overshoots_less_than_pid_at_onset(cfg):
    mpc = compute_metrics(simulate("paper-braking-mu-drop", controller="mpc", config=cfg), cfg)
    pid = compute_metrics(simulate("paper-braking-mu-drop", controller="pid", config=cfg), cfg)
    assert mpc["overshoot_onset_pp"] < pid["overshoot_onset_pp"]


@pytest.mark.parametrize("lkx", [0.7, 1.5])
def test_esc_finds_the_optimum_of_other_tires(lkx):
    """Softer / stiffer tires move the optimum to ~6.6 % / ~3.1 %; the ESC follows from 3 %."""
    cfg = load_config(overrides={"tire": {"LKX": lkx}})
    m = compute_metrics(simulate("paper-esc-cycles", controller="mpc-esc", config=cfg,
                                 duration=30.0), cfg)
    assert abs(m["kappa_opt_true"] - 0.044) > 0.012
    assert abs(m["esc_error_final"]) <= 0.0025
    assert m["esc_time_within_0p25"] is not None


def test_esc_operates_closer_to_the_optimum_than_sliding_mode(cfg):
    esc = simulate("paper-esc-cycles", controller="mpc-esc", config=cfg, duration=40.0)
    smc = simulate("paper-esc-cycles", controller="pid-smc", config=cfg, duration=40.0)
    assert operating_spread(esc) < operating_spread(smc)
    m = compute_metrics(esc, cfg)
    assert abs(m["kappa_hat_final"] - m["kappa_opt_true"]) <= 0.0025


def launch_figures(res):
    """(s from the driver's request until the mean rear slip, over 20 ms, first reaches 90 % of
    the reference; share of the samples after 0.5 s, while the torque is below the request,
    with the slip within 30 % of the reference)."""
    from wheelslip.sim.series import paper_kappa

    k = 0.5 * (paper_kappa(res, "RL") + paper_kappa(res, "RR"))
    k = np.convolve(k, np.ones(4) / 4, mode="same")
    ref, act = res["kappa_ref"], res["ctrl_active"] > 0.5
    t0 = res.t[np.flatnonzero(res["torque_request"] > 1.0)[0]]
    reached = np.flatnonzero((res.t >= t0) & act & (k >= 0.9 * ref))
    limited = act & (res.t > t0 + 0.5) & (res["motor_torque_cmd"] < res["torque_request"] - 1)
    held = np.mean(np.abs(k[limited] - ref[limited]) <= 0.3 * np.abs(ref[limited]))
    return res.t[reached[0]] - t0, held


@pytest.mark.parametrize("name", ["mpc", "mpc-esc"])
def test_launch_control_from_walking_pace(cfg, name):
    """From 0.5 m/s at full pedal: without control the rears spin up to the rev limiter (lost
    control); with it the slip reaches the reference within 0.3 s and holds it while the road
    limits the torque (at walking pace the reference is a slip speed, launch_slip_speed)."""
    res = simulate("launch", controller=name, config=cfg)
    free = simulate("launch", controller="none", config=cfg)
    m, mf = compute_metrics(res, cfg), compute_metrics(free, cfg)
    assert mf["lost_control"] and mf["time_rear_spinning_s"] > 2.0
    assert not m["lost_control"] and m["time_rear_spinning_s"] < 0.5
    assert m["v_end_mps"] > mf["v_end_mps"] + 4.0  # more traction than spinning wheels
    t_reach, held = launch_figures(res)
    assert t_reach <= 0.3 and held >= 0.9
    slow = simulate("launch", controller=name, config=load_config(overrides={
        "controller": {"supervisor": {"launch_slip_speed": 0.0}}}))
    assert m["v_end_mps"] > compute_metrics(slow, cfg)["v_end_mps"] + 0.5  # the floor's gain
