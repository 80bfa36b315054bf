"""Faults in sweeps: ``faults.events`` parameters, ``sweep.config`` over several cars, the
dropouts through ``simulate(faults=...)`` equal to the former driver wrapper, unchanged keys of
fault-free runs, and the report's fault section."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from wheelslip.config import config_hash
from wheelslip.errors import ConfigError
from wheelslip.scenarios import get_scenario
from wheelslip.sim.runner import simulate
from wheelslip.sweep import FaultsConfig, load_sweep, parse_sweep, plan_runs, run_sweep
from wheelslip.sweep.faults import with_faults
from wheelslip.sweep.report import write_report
from wheelslip.sweep.runs import _digest, simulate_run

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
BASE = {"sweep": {"scenario": "paper-tuning-manoeuvre", "controllers": ["mpc-esc"], "seed": 3,
                  "duration": 1.5}}


def test_event_parameters_and_cars_combine(tmp_path):
    data = copy.deepcopy(BASE)
    data["parameters"] = {
        "sweep.config": {"values": ["defaults", str(EXAMPLES / "gt_car.toml")]},
        "faults.events.0": {"values": [{"kind": "stuck", "channel": "omega_RL"},
                                       {"kind": "lost", "channel": "motor_torque"}]},
        "faults.events.0.start": {"values": [0.5, 1.0]},
    }
    runs = plan_runs(parse_sweep(data, base_dir=str(tmp_path)))
    assert len(runs) == 8
    got = {(r.config.vehicle.body.mass, r.faults.events[0].kind, r.faults.events[0].start)
           for r in runs}
    assert len(got) == 8
    assert {r.config.vehicle.name for r in runs} == {
        "electric endurance race car (wheelslip default)", "electric GT race car (example)"}
    # the faults travel in the run, not in its configuration
    assert all(r.config.faults == FaultsConfig() for r in runs)


def test_the_campaign_file_plans_its_runs():
    spec = load_sweep(EXAMPLES / "sweep_faults.toml")
    runs = plan_runs(spec)
    assert len(runs) == 14 * 3 * 5
    kinds = {e.kind for r in runs for e in r.faults.events}
    assert kinds == {"stuck", "zero", "offset", "gain", "sign", "noise", "delay", "limit",
                     "lost"}
    assert len({r.config.vehicle.name for r in runs}) == 5


@pytest.mark.parametrize("path, words", [
    ("faults.events.x.start", "expected an event number"),
    ("faults.events.0.strt", "expected a field of an event"),
    ("sweep.seed", "expected sweep.config"),
])
def test_bad_fault_parameters_are_one_line(path, words):
    data = copy.deepcopy(BASE)
    data["parameters"] = {path: {"values": [1.0]}}
    with pytest.raises(ConfigError, match=words) as err:
        parse_sweep(data)
    assert "\n" not in str(err.value)


def test_a_bad_fault_value_names_the_run_and_field():
    data = copy.deepcopy(BASE)
    data["parameters"] = {"faults.events.0": {"values": [{"kind": "gain", "channel": "ax",
                                                          "start": 1.0}]}}
    with pytest.raises(ConfigError, match=r"faults: events.0.value: expected the factor"):
        plan_runs(parse_sweep(data))


def test_fault_free_run_keys_and_seeds_are_todays():
    # the key's payload as it was before fault events existed: the [faults] dump of the
    # dropout fields alone (sweep_friction.toml: 4-period dropouts)
    for r in plan_runs(load_sweep(EXAMPLES / "sweep_friction.toml"))[:4]:
        old = {"wheel_dropout_prob": r.faults.wheel_dropout_prob, "wheel_dropout_samples": 4,
               "wheel_dropout_mode": "hold", "wheel_dropout_wheels": ["FL", "FR", "RL", "RR"]}
        payload = {"config": config_hash(r.config),
                   "controller_set": r.config.controller.model_dump(mode="json",
                                                                    exclude_unset=True),
                   "scenario": r.scenario, "controller": r.controller, "seed": r.seed,
                   "duration": r.duration, "faults": old}
        assert _digest(payload)[:16] == r.key


def test_dropouts_through_simulate_equal_the_driver_wrapper():
    data = copy.deepcopy(BASE)
    data["faults"] = {"wheel_dropout_prob": 0.05, "wheel_dropout_samples": 2}
    run = plan_runs(parse_sweep(data))[0]
    new = simulate_run(run)
    sc = with_faults(get_scenario(run.scenario), run.faults, run.seed,
                     run.config.vehicle.sensors.wheel_radius)
    old = simulate(sc, controller=run.controller, config=run.config, seed=run.seed,
                   duration=run.duration, backend="python")
    assert new.meta["loop"].startswith("compiled")  # the dropouts' table, against the wrapper
    for ch in old.channels:
        np.testing.assert_array_equal(new[ch], old[ch], err_msg=ch)


def test_the_report_lists_each_fault_kept_or_lost(tmp_path):
    data = copy.deepcopy(BASE)
    data["sweep"]["duration"] = 1.0
    data["parameters"] = {"faults.events.0": {"values": [
        {"kind": "lost", "channel": "motor_torque", "start": 0.5},
        {"kind": "sign", "channel": "omega_RL", "start": 0.5}]}}
    path = tmp_path / "f.toml"
    import tomli_w

    path.write_text(tomli_w.dumps(data))
    spec = load_sweep(path)
    run_sweep(spec, tmp_path / "out", workers=1)
    text = write_report(spec, tmp_path / "out").read_text()
    assert "## Faults" in text
    assert "| lost motor_torque @ 0.5 s | `mpc-esc` | 1 | 1 | 0 |  |  | " in text
    assert "| sign omega_RL @ 0.5 s | `mpc-esc` | 1 |" in text
    from wheelslip.sweep import RunStore

    with RunStore(tmp_path / "out" / "runs.sqlite") as st:
        rows = st.rows()
    assert all(r["metrics"]["fault_onset_s"] == 0.5 for r in rows)
    detect = {json.loads(json.dumps(r["params"]))["faults.events.0"]["kind"]:
              r["metrics"]["fault_detect_s"] for r in rows}
    assert detect["lost"] is None  # the motor's torque is not a sensor the diagnosis checks
    assert 0.0 <= detect["sign"] <= 0.1  # a wheel reading backwards is named within 0.1 s
    assert json.dumps(rows[0]["metrics"])  # stored as JSON
