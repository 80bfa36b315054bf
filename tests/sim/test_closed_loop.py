"""Closed-loop figures on the full plant: the paper's claims as assertions."""

import numpy as np
import pytest

from wheelslip.reproduce import operating_spread
from wheelslip.sim.config import load_config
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


@pytest.mark.parametrize("model,settled", [("none", 2.0), ("delay-lag", 2.5)])
def test_launch_control_from_walking_pace(cfg, model, settled):
    """From 0.5 m/s at full pedal: without control the rears spin up to the rev limiter; the
    MPC (slip-velocity outputs, so its loop gain does not grow as the speed falls) holds them.
    The paper's prediction model settles from 2 s (the original bound); ours with the actuator
    path cuts deeper after the start and settles from 2.5 s (measured 3.25 % at 2.0 s, 4.23 %
    at 2.5 s), in exchange for no onset overshoot at speed and stability with long delays."""
    mcfg = load_config(overrides={"controller": {"mpc": {"actuator_model": model}}})
    res = simulate("launch", controller="mpc", config=mcfg)
    free = simulate("launch", controller="none", config=cfg)
    m, mf = compute_metrics(res, cfg), compute_metrics(free, cfg)
    assert mf["time_rear_spinning_s"] > 2.0 and m["time_rear_spinning_s"] == 0.0
    assert m["v_end_mps"] > mf["v_end_mps"] + 2.0  # more traction than spinning wheels
    rear = np.column_stack([res["kappa_RL"], res["kappa_RR"]])
    assert np.all(rear[res.t > 0.5] < 0.1)
    assert np.all(np.abs(rear[res.t > settled] - 0.046) < 0.01)  # 4.4 % driving = 4.6 % ISO
