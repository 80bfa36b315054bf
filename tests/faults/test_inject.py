"""Fault injection in the closed loop: each kind changes exactly the channel it names, from its
onset to its end; a fault-free run (and its configuration hash) is what it was before faults
existed; bad specifications are one line naming the field."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.config import HASH_NEUTRAL, config_hash
from wheelslip.control.config import DiagnosisConfig
from wheelslip.errors import ConfigError
from wheelslip.faults import FaultsConfig
from wheelslip.setup.config import load_config
from wheelslip.sim.runner import simulate

SC, T = "launch", 1.5
ON, OFF = 0.5, 1.0  # the fault window of the sensor tests (s)
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
#: The dump of the sweep's [faults] before fault events existed (sweep keys and seeds hash it).
OLD_DUMP = {"wheel_dropout_prob": 0.0, "wheel_dropout_samples": 1, "wheel_dropout_mode": "hold",
            "wheel_dropout_wheels": ["FL", "FR", "RL", "RR"]}


def _faults(**ev) -> FaultsConfig:
    return FaultsConfig(events=[{"start": ON, "duration": OFF - ON, **ev}])


@pytest.fixture(scope="module")
def clean():
    """The launch without control (sensor faults then change only what the ECU reads: the
    driver's request passes through)."""
    return simulate(SC, controller="none", duration=T, loop="python")


def _meas(res, channel: str) -> np.ndarray:
    name = {"omega_FL": "meas_omega_FL", "omega_RL": "meas_omega_RL", "ax": "meas_ax",
            "yaw_rate": "meas_yaw_rate"}.get(channel, channel)
    return res[name]


def _only_changed(res, clean, names: set[str]) -> None:
    for ch in clean.channels:
        if ch not in names:
            np.testing.assert_array_equal(res[ch], clean[ch], err_msg=ch)


@pytest.mark.parametrize("kind, value", [("stuck", None), ("zero", None), ("offset", 3.0),
                                         ("gain", 0.97), ("sign", None), ("noise", 2.0),
                                         ("delay", 0.02)])
def test_each_sensor_kind_changes_its_channel_in_its_window(clean, kind, value):
    res = simulate(SC, controller="none", duration=T, faults=_faults(
        kind=kind, channel="omega_RL", value=value))
    t, x, x0 = res.t, res["meas_omega_RL"], clean["meas_omega_RL"]
    w = (t >= ON - 1e-9) & (t < OFF - 1e-9)
    np.testing.assert_array_equal(x[~w], x0[~w])  # before the onset and after the end
    _only_changed(res, clean, {"meas_omega_RL"})  # the car and every other channel
    expected = {
        "stuck": np.full(w.sum(), x0[w][0]), "zero": np.zeros(w.sum()), "offset": x0[w] + 3.0,
        "gain": x0[w] * 0.97, "sign": -x0[w], "delay": x0[np.flatnonzero(w) - 4],
    }
    if kind == "noise":
        d = x[w] - x0[w]
        assert abs(np.std(d) - 2.0) < 0.4 and abs(np.mean(d)) < 0.6
    else:
        np.testing.assert_array_equal(x[w], expected[kind])
    assert res.meta["loop"] == "python" and res.meta["faults"]["events"][0]["kind"] == kind


def test_a_front_wheel_fault_reaches_the_ecus_vx_est(clean):
    res = simulate(SC, controller="none", duration=T, faults=_faults(kind="zero",
                                                                     channel="omega_FL"))
    w = (res.t >= ON - 1e-9) & (res.t < OFF - 1e-9)
    assert np.all(res["meas_omega_FL"][w] == 0.0)
    r = load_config().vehicle.sensors.wheel_radius
    np.testing.assert_allclose(res["vx_est"][w], r * 0.5 * res["meas_omega_FR"][w], rtol=1e-12)
    _only_changed(res, clean, {"meas_omega_FL", "vx_est"})


@pytest.mark.parametrize("channel, recorded", [("steering", "steering"), ("ax", "meas_ax"),
                                               ("yaw_rate", "meas_yaw_rate")])
def test_other_sensors_change_what_the_ecu_reads_not_the_car(clean, channel, recorded):
    res = simulate(SC, controller="none", duration=T, faults=_faults(kind="offset",
                                                                     channel=channel, value=0.1))
    w = (res.t >= ON - 1e-9) & (res.t < OFF - 1e-9)
    np.testing.assert_allclose(res[recorded][w], clean[recorded][w] + 0.1, rtol=0, atol=1e-12)
    _only_changed(res, clean, {recorded})


def test_a_driver_input_fault_reaches_the_controller():
    # the torque request the ECU reads, stuck at its launch value of 0 -> the car does not go
    f = FaultsConfig(events=[{"kind": "zero", "channel": "torque_request", "start": 0.0}])
    res = simulate(SC, controller="none", duration=0.5, faults=f)
    assert np.all(res["torque_request"] == 0.0) and np.all(res["motor_torque_cmd"] == 0.0)


@pytest.mark.parametrize("ev, check", [
    ({"kind": "limit", "share": 0.3}, lambda tgt, cmd: np.all(tgt == np.minimum(cmd, 150.0))),
    ({"kind": "lost"}, lambda tgt, cmd: np.all(tgt == 0.0)),
    # (the target is also the motor's power envelope: at speed it is below the command)
    ({"kind": "offset", "value": -100.0},
     lambda tgt, cmd: tgt[0] == cmd[0] - 100.0 and np.all(tgt <= cmd - 100.0)),
])
def test_actuator_faults_act_between_the_controller_and_the_motor(clean, ev, check):
    res = simulate(SC, controller="none", duration=T, faults=_faults(channel="motor_torque",
                                                                     **ev))
    # the controller's command is recorded as it was (the driver's request)
    np.testing.assert_array_equal(res["motor_torque_cmd"], clean["motor_torque_cmd"])
    t = res.t
    k = np.flatnonzero((t >= ON - 1e-9) & (t < OFF - 1e-9))
    # the motor's target follows the faulty command one sample later (the plant's input of
    # period k shows in the outputs of period k + 1); before the onset nothing differs
    assert check(res["motor_torque_target"][k + 1], res["motor_torque_cmd"][k])
    np.testing.assert_array_equal(res["motor_torque_target"][: k[0] + 1],
                                  clean["motor_torque_target"][: k[0] + 1])
    assert not np.array_equal(res["vx"], clean["vx"])


def test_until_the_end_without_duration(clean):
    f = FaultsConfig(events=[{"kind": "stuck", "channel": "omega_RL", "start": ON}])
    res = simulate(SC, controller="none", duration=T, faults=f)
    w = res.t >= ON - 1e-9
    assert np.all(res["meas_omega_RL"][w] == clean["meas_omega_RL"][w][0])


def test_fault_free_runs_are_todays(clean):
    # no fault, an empty [faults], and a fault that starts after the run: bit for bit the same
    for f in (None, FaultsConfig(), FaultsConfig(events=[{"kind": "zero", "channel": "ax",
                                                         "start": 100.0}])):
        res = simulate(SC, controller="none", duration=T, loop="python", faults=f)
        for ch in clean.channels:
            np.testing.assert_array_equal(res[ch], clean[ch], err_msg=ch)
    # the compiled loop still runs a fault-free run, and not a faulty one
    assert simulate(SC, controller="none", duration=0.2).meta["loop"].startswith("compiled")
    with pytest.raises(ConfigError, match="faults run in the Python loop"):
        simulate(SC, controller="none", duration=0.2, loop="compiled",
                 faults=_faults(kind="zero", channel="ax"))


#: Settings added after the fault injection, each hash-neutral at its default (a run's seed
#: and provenance, and every sweep's noise draws, stay): their paths in the dump.
ADDED = (("vehicle", "drivetrain"), ("vehicle", "sensors", "ground_speed"),
         ("vehicle", "sensors", "ground_speed_noise"), ("vehicle", "sensors", "ground_speed_delay"),
         ("controller", "split"), ("controller", "estimator", "driven_wheels"),
         ("controller", "estimator", "settle_time"), ("controller", "estimator", "ground_speed"),
         ("controller", "estimator", "ground_speed_noise"),
         ("controller", "estimator", "ground_speed_delay"),
         ("controller", "estimator", "bound_time"),
         ("controller", "supervisor", "launch_slip_fade_speed"),
         ("controller", "model", "cornering_stiffness_rear"),
         ("controller", "model", "cornering_stiffness_load1"),
         ("controller", "model", "cornering_stiffness_load2"))


@pytest.mark.parametrize("car", [None, "gt_car.toml", "fs_car.toml", "light_car.toml",
                                 "heavy_car.toml"])
def test_a_fault_free_configuration_hashes_as_before(car):
    cfg = load_config(None if car is None else EXAMPLES / car)
    dump = cfg.model_dump(mode="json")
    assert "faults" not in dump  # the configuration's dump has no trace of [faults] ...
    # ... and the diagnosis settings added with results-neutral defaults none either
    diag = dump["controller"]["diagnosis"]
    for name, f in DiagnosisConfig.model_fields.items():
        if f.json_schema_extra == HASH_NEUTRAL:
            assert diag.pop(name) == f.default, name
    for *where, name in ADDED:  # nor the later ones
        section = dump
        for key in where:
            section = section[key]
        section.pop(name)
    blob = json.dumps(dump, sort_keys=True, separators=(",", ":"))
    assert config_hash(cfg) == hashlib.sha256(blob.encode()).hexdigest()[:16]
    assert FaultsConfig().model_dump(mode="json") == OLD_DUMP  # ... nor the sweep's faults
    faulty = cfg.model_copy(update={"faults": _faults(kind="zero", channel="ax")})
    assert config_hash(faulty) != config_hash(cfg)  # a faulty one hashes its faults


def test_faults_from_a_configuration_file(tmp_path, clean):
    p = tmp_path / "f.toml"
    p.write_text('[[faults.events]]\nkind = "zero"\nchannel = "omega_RL"\nstart = 0.5\n'
                 'duration = 0.5\n')
    res = simulate(SC, controller="none", duration=T, config=load_config(p))
    w = (res.t >= ON - 1e-9) & (res.t < OFF - 1e-9)
    assert np.all(res["meas_omega_RL"][w] == 0.0)
    np.testing.assert_array_equal(res["meas_omega_RL"][~w], clean["meas_omega_RL"][~w])


@pytest.mark.parametrize("event, words", [
    ({"kind": "stuck", "channel": "omega_XX", "start": 1.0}, "faults.events.0.channel"),
    ({"kind": "offset", "channel": "ax", "start": 1.0}, "faults.events.0.value: expected the "
                                                         "offset"),
    ({"kind": "stuck", "channel": "ax", "start": -1.0}, "faults.events.0.start: expected a "
                                                         "number >= 0"),
    ({"kind": "lost", "channel": "ax", "start": 1.0}, "faults.events.0.kind: expected one of "
                                                       "stuck"),
    ({"kind": "stuck", "channel": "ax", "start": 1.0, "value": 2.0},
     "faults.events.0.value: expected none"),
    ({"kind": "limit", "channel": "motor_torque", "start": 1.0, "value": 1.0, "share": 0.5},
     "faults.events.0.value: expected either value or share"),
    ({"kind": "stuck", "channel": "ax", "start": 1.0, "duration": 0.0},
     "faults.events.0.duration: expected a number > 0"),
    ({"kind": "stuck", "channel": "ax", "strt": 1.0}, "faults.events.0.strt: unknown key 'strt' "
                                                      "(valid keys: kind, channel, start"),
    ({"kind": "noise", "channel": "ax", "start": 1.0, "value": -1.0},
     "faults.events.0.value: expected the noise"),
])
def test_bad_fault_specifications_are_one_line(tmp_path, event, words):
    import tomli_w

    p = tmp_path / "bad.toml"
    p.write_text(tomli_w.dumps({"faults": {"events": [event]}}))
    with pytest.raises(ConfigError, match=None) as err:
        load_config(p)
    msg = str(err.value)
    assert words in msg and "\n" not in msg, msg
    out = CliRunner().invoke(app, ["simulate", SC, "--config", str(p), "--duration", "0.1",
                                   "--no-plots", "--out", str(tmp_path / "o")])
    assert out.exit_code == 2 and out.output.count("\n") == 1 and words in out.output


def test_bus_faults_need_the_sil_and_a_delay_fits_the_period(tmp_path):
    with pytest.raises(ConfigError, match="'ecu' .kill.: expected in `wheelslip sil` only"):
        simulate(SC, duration=0.1, faults=FaultsConfig(events=[
            {"kind": "kill", "channel": "ecu", "start": 0.05}]))
    with pytest.raises(ConfigError, match="expected a multiple of the period"):
        simulate(SC, duration=0.1, faults=_faults(kind="delay", channel="ax", value=0.0123))
