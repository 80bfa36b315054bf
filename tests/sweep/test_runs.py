"""Keyed runs: stable keys, shared noise seeds across controllers, road edits, config round trip;
wheel-speed dropouts."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from wheelslip.scenarios import get_scenario
from wheelslip.setup.config import load_config
from wheelslip.setup.derive import RADIUS_FIELDS
from wheelslip.sim.runner import simulate
from wheelslip.sweep import FaultsConfig, parse_sweep, plan_runs, simulate_run, write_run_config
from wheelslip.sweep.faults import DropoutDriver, with_faults
from wheelslip.sweep.runs import normalise, run_key

from .conftest import SMALL


def _spec(**changes):
    d = copy.deepcopy(SMALL)
    for k, v in changes.items():
        d[k].update(v) if isinstance(v, dict) else d.__setitem__(k, v)
    return parse_sweep(d)


def test_keys_stable_and_distinct() -> None:
    a, b = plan_runs(_spec()), plan_runs(_spec())
    assert [r.key for r in a] == [r.key for r in b]
    assert len({r.key for r in a}) == len(a) == 8
    # controllers on the same condition share the noise seed; conditions do not
    by_cond: dict[tuple, set[int]] = {}
    for r in a:
        by_cond.setdefault(tuple(sorted(r.params.items())), set()).add(r.seed)
    assert all(len(s) == 1 for s in by_cond.values())
    assert len({next(iter(s)) for s in by_cond.values()}) == len(by_cond)
    # the sweep seed changes every draw and every noise seed, hence every key
    c = plan_runs(_spec(sweep={"seed": 8}))
    assert not {r.key for r in a} & {r.key for r in c}
    assert all(r.config.simulation.seed == r.seed for r in a)


def test_repeats_give_new_noise_seeds() -> None:
    runs = plan_runs(_spec(sweep={"repeats": 3}))
    assert len(runs) == 24
    assert len({(r.seed, r.controller) for r in runs}) == 24


def test_duplicate_points_run_once() -> None:
    d = copy.deepcopy(SMALL)
    d["sweep"]["samples"] = 10  # 10 draws from 2 choices: at most 2 distinct conditions
    d["parameters"] = {"controller.mpc.N": {"choice": [300, 400]}}
    spec = parse_sweep(d)
    assert len(spec.points()) == 10
    runs = plan_runs(spec)
    assert len({r.key for r in runs}) == len(runs) == 4


def test_road_parameter_edits_the_scenario_road() -> None:
    runs = plan_runs(_spec())
    sc_road = get_scenario("paper-tuning-manoeuvre").road
    for r in runs:
        assert r.config.road.mu == r.params["road.mu"]
        assert [list(s) for s in r.config.road.time_steps] == sc_road["time_steps"]


def test_run_config_round_trip(tmp_path: Path) -> None:
    d = copy.deepcopy(SMALL)
    d["parameters"]["controller.mpc.N"] = {"values": [300]}
    d["parameters"]["vehicle.body.mass"] = {"values": [1111.0]}
    for run in plan_runs(parse_sweep(d))[:2]:
        p = write_run_config(run, tmp_path / f"{run.key}.toml")
        cfg = normalise(load_config(p))
        assert run_key(cfg, run.scenario, run.controller, cfg.simulation.seed, run.duration,
                       run.faults) == run.key
        assert cfg.controller.mpc.N == 300 and cfg.vehicle.body.mass == 1111.0
        # the car still fills the controller's model (fields left unset stay unset): only the
        # ECU's radius model, derived from the nominal car, is pinned there
        pinned = cfg.controller.model_dump(exclude_unset=True).get("model", {})
        assert {f"model.{k}" for k in pinned} <= set(RADIUS_FIELDS)


def test_no_fault_is_the_plain_simulation() -> None:
    run = plan_runs(_spec())[0]
    a = simulate_run(run)
    b = simulate("paper-tuning-manoeuvre", controller=run.controller, config=run.config,
                 seed=run.seed, duration=run.duration)
    for k in b.channels:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def _dropout_run(mode: str, prob: float = 0.05, samples: int = 3):
    d = copy.deepcopy(SMALL)
    d["parameters"] = {}
    d["faults"] = {"wheel_dropout_prob": prob, "wheel_dropout_samples": samples,
                   "wheel_dropout_mode": mode}
    d["sweep"]["controllers"] = ["mpc-esc"]
    d["sweep"]["duration"] = 4.0
    return plan_runs(parse_sweep(d))[0]


def test_hold_dropouts_hold_the_last_sample() -> None:
    run = _dropout_run("hold")
    res = simulate_run(run)
    clean = simulate(
        "paper-tuning-manoeuvre", controller="mpc-esc", config=run.config, seed=run.seed,
        duration=run.duration,
    )
    n = res.t.size
    total_held = 0
    for w in ("FL", "FR", "RL", "RR"):
        m = res[f"meas_omega_{w}"]
        held = np.flatnonzero(m[1:] == m[:-1]) + 1  # noise makes honest repeats impossible
        total_held += held.size
        assert np.all(np.isfinite(m))
    # dropouts start with p = 0.05 per period and last 3 periods: about 3p/(1+2p) of samples
    expect = 4 * n * 3 * 0.05 / (1 + 2 * 0.05)
    assert 0.7 * expect < total_held < 1.3 * expect
    assert np.all(np.diff(clean["meas_omega_RL"]) != 0.0)


def test_dropouts_reach_controller() -> None:
    """The controller sees the faulty wheel speeds (the wrapper edits the measurement before the
    controller's step): NaN rear wheel speeds change its commands."""
    run = _dropout_run("nan", prob=0.02, samples=2)
    res = simulate_run(run)
    clean = simulate("paper-tuning-manoeuvre", controller="mpc-esc", config=run.config,
                     seed=run.seed, duration=run.duration)
    lost = np.any([np.isnan(res[f"meas_omega_{w}"]) for w in ("FL", "FR", "RL", "RR")], axis=0)
    assert lost.sum() > 10
    first = np.flatnonzero(lost)[0]
    cmd, cmd0 = res["motor_torque_cmd"], clean["motor_torque_cmd"]
    np.testing.assert_array_equal(cmd[:first], cmd0[:first])  # identical until the first loss
    assert np.any(cmd[first:] != cmd0[first:])
    # the controller's speed estimate (recorded as vx_est) rides through the dropouts
    assert np.isnan(res["meas_omega_FL"]).any() or np.isnan(res["meas_omega_FR"]).any()
    assert np.all(np.isfinite(res["vx_est"]))
    assert np.max(np.abs(res["vx_est"] / res["vx"] - 1.0)) < 0.01


def test_dropout_driver_seeded_and_selective() -> None:
    from wheelslip.scenarios import TorqueLimits
    from wheelslip.signals import Measurement

    f = FaultsConfig(wheel_dropout_prob=0.3, wheel_dropout_wheels=["RL"])
    sc = get_scenario("launch")

    def lost_pattern(seed: int) -> list[bool]:
        drv = DropoutDriver(sc.make_driver(), f, seed, 0.33)
        drv.reset(TorqueLimits(500.0, 500.0))
        out = []
        for k in range(200):
            m = Measurement(t=k * 0.005, wheel_speed=np.array([1.0, 2.0, 3.0, 4.0]) + k)
            drv.step(m)
            assert m.wheel_speed[[0, 1, 3]].tolist() == [1.0 + k, 2.0 + k, 4.0 + k]
            out.append(bool(m.wheel_speed[2] != 3.0 + k))
        return out

    a = lost_pattern(5)
    assert a == lost_pattern(5) and a != lost_pattern(6)
    assert 40 < sum(a) < 80
    assert with_faults(sc, FaultsConfig(), 1, 0.33) is sc


@pytest.mark.parametrize("bad", [{"wheel_dropout_prob": 1.5}, {"wheel_dropout_mode": "zero"},
                                 {"wheel_dropout_wheels": ["XX"]}])
def test_bad_faults_refused(bad) -> None:
    from wheelslip.errors import ConfigError

    d = copy.deepcopy(SMALL)
    d["faults"] = bad
    with pytest.raises(ConfigError, match="faults"):
        parse_sweep(d)


def test_every_run_takes_the_derived_defaults_of_the_nominal_car() -> None:
    """A controller does not know the draw: a run on a stiffer tire keeps the ESC start and the
    understeer gradient derived for the nominal car; what the manoeuvre or the base sets stays."""
    from wheelslip.setup.derive import derived_overrides
    from wheelslip.sweep.runs import resolve

    spec = _spec(parameters={"tire.LKX": {"values": [1.6]}, "road.mu": {"values": [0.6]}})
    cfg, _ = resolve(spec, {"tire.LKX": 1.6, "road.mu": 0.6})
    nominal = derived_overrides(load_config(None))
    stiff = derived_overrides(load_config(None, overrides={"tire": {"LKX": 1.6}}))
    assert stiff["esc"]["kappa_init"] != pytest.approx(nominal["esc"]["kappa_init"])
    assert cfg.controller.esc.kappa_init == nominal["esc"]["kappa_init"]
    assert (cfg.controller.stability.understeer_gradient
            == nominal["stability"]["understeer_gradient"])
    cycles = _spec(sweep={"scenario": "paper-esc-cycles"})
    cfg, _ = resolve(cycles, {"tire.LKX": 1.0, "road.mu": 0.6})
    assert cfg.controller.esc.kappa_init == 0.03  # the cycles' own start, as in the paper
