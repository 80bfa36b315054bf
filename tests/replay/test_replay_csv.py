"""Replay of CSV logs: simulate's own result.csv reproduces its command exactly; foreign logs go
through MAP.toml; missing and out-of-range channels are one line; gaps take the bad-input path."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.errors import ReplayError
from wheelslip.replay import load_map, replay, sample_and_hold
from wheelslip.setup.config import load_config

from .conftest import SCENARIO

runner = CliRunner()


def test_replaying_result_csv_reproduces_the_command_exactly(sim_run):
    res, path = sim_run
    rep = replay(path, "mpc-esc", load_config(), scenario=SCENARIO)
    c = rep.columns
    np.testing.assert_array_equal(c["t"], res.t)
    assert np.max(np.abs(c["motor_torque_cmd"] - res["motor_torque_cmd"])) <= 1e-9
    assert c["ctrl_active"].max() == 1.0  # the controller did take over: a real test
    np.testing.assert_array_equal(c["vx_est"], res["vx_est"])
    np.testing.assert_array_equal(c["kappa_hat"], res["ctrl_kappa_hat"])


def test_result_csv_round_trips_its_floats(sim_run):
    res, path = sim_run
    df = pd.read_csv(path)
    np.testing.assert_array_equal(df["meas_omega_RL"].to_numpy(), res["meas_omega_RL"])


def _foreign(res, path):
    """The run as a foreign logger writes it: ms, rpm, g, deg, %, other names and order."""
    rpm = 60.0 / (2.0 * math.pi)
    df = pd.DataFrame({
        "Time_ms": res.t * 1e3,
        **{f"WhlSpd{p}": res[f"meas_omega_{p}"] * rpm for p in ("FL", "FR", "RL", "RR")},
        "AccX": res["meas_ax"] / 9.80665, "AccY": res["meas_ay"] / 9.80665,
        "YawRate": np.degrees(res["meas_yaw_rate"]), "TrqReq": res["torque_request"],
        "BrkPdl": 100.0 * res["brake_pedal"], "SteerAng": np.degrees(res["steering"]) + 1.0,
    })
    df.to_csv(path, index=False)
    return path


MAP = """
[time]
name = "Time_ms"
unit = "ms"

[channels]
meas_omega_FL = { name = "WhlSpdFL", unit = "rpm" }
meas_omega_FR = { name = "WhlSpdFR", unit = "rpm" }
meas_omega_RL = { name = "WhlSpdRL", unit = "rpm" }
meas_omega_RR = { name = "WhlSpdRR", unit = "rpm" }
meas_ax = { name = "AccX", unit = "g" }
meas_ay = { name = "AccY", unit = "g" }
meas_yaw_rate = { name = "YawRate", unit = "deg/s" }
torque_request = { name = "TrqReq", unit = "N m" }
brake_pedal = { name = "BrkPdl", unit = "%" }
steering = { name = "SteerAng", unit = "deg", offset = -0.017453292519943295 }
"""


def test_foreign_csv_through_a_map(sim_run, tmp_path):
    res, _ = sim_run
    log = _foreign(res, tmp_path / "car.csv")
    (tmp_path / "map.toml").write_text(MAP)
    rep = replay(log, "mpc-esc", load_config(), cmap=load_map(tmp_path / "map.toml"),
                 scenario=SCENARIO)
    assert rep.columns["t"].size == res.t.size
    np.testing.assert_allclose(rep.logged["meas_omega_RL"], res["meas_omega_RL"], rtol=1e-12)
    # unit conversions may round in the last bit (measured: the command still equal, 0 N m)
    assert np.max(np.abs(rep.columns["motor_torque_cmd"] - res["motor_torque_cmd"])) < 1e-6


def test_wrong_unit_is_one_line_naming_the_channel(sim_run, tmp_path):
    res, _ = sim_run
    log = _foreign(res, tmp_path / "car.csv")
    (tmp_path / "map.toml").write_text(MAP.replace('"WhlSpdRL", unit = "rpm"',
                                                   '"WhlSpdRL", unit = "rad/s"'))
    args = ["replay", str(log), "--controller", "mpc-esc", "--map", str(tmp_path / "map.toml")]
    out = runner.invoke(app, [*args, "--out", str(tmp_path / "o")])
    assert out.exit_code == 2
    assert out.output.count("\n") == 1 and "Traceback" not in out.output
    assert "meas_omega_RL" in out.output and "out of range" in out.output


def test_missing_channel_is_one_line(sim_run, tmp_path):
    res, path = sim_run
    df = pd.read_csv(path).drop(columns=["meas_ay"])
    df.to_csv(tmp_path / "cut.csv", index=False)
    out = runner.invoke(app, ["replay", str(tmp_path / "cut.csv"), "--controller", "mpc-esc",
                              "--out", str(tmp_path / "o")])
    assert out.exit_code == 2 and out.output.count("\n") == 1
    assert "meas_ay missing" in out.output


@pytest.mark.parametrize("text, word", [
    ("[channels]\nmeas_ax = { name = 'AccX', unit = 'rpm' }\n", "meas_ax.unit"),
    ("[channels]\nvx = 'Speed'\n", "'vx'"),
    ("[log]\nstale_after = -1\n", "stale_after"),
    ("[chanels]\n", "[chanels]"),
])
def test_bad_maps_are_refused_naming_the_field(tmp_path, text, word):
    (tmp_path / "m.toml").write_text(text)
    with pytest.raises(ReplayError, match="--map") as err:
        load_map(tmp_path / "m.toml")
    assert word in str(err.value)


def test_gaps_and_nans_take_the_bad_input_path(sim_run, tmp_path):
    res, path = sim_run
    df = pd.read_csv(path)
    k0 = int(np.argmax(res["ctrl_active"] > 0.5)) + 20  # while active
    df.loc[k0 : k0 + 59, "meas_omega_RL"] = np.nan  # 0.3 s of a dead wheel-speed sensor
    df = df.drop(index=range(k0 + 100, k0 + 130))  # 0.15 s of lost rows: stale after 0.05 s
    df.to_csv(tmp_path / "gappy.csv", index=False)
    c = replay(tmp_path / "gappy.csv", "mpc-esc", load_config(), scenario=SCENARIO).columns
    assert c["t"].size == res.t.size  # the grid follows the timestamps, not the rows
    modes = c["ctrl_mode_id"]
    assert modes[k0 + 1] == 2 and 3 in modes[k0 : k0 + 60]  # hold, then back to the driver
    assert 3 in modes[k0 + 100 : k0 + 131]
    assert np.all(np.isfinite(c["motor_torque_cmd"]))


def test_sample_and_hold_takes_the_latest_sample_and_marks_stale():
    t_log = np.array([0.0, 0.0031, 0.0102, 0.2])
    v = np.array([1.0, 2.0, 3.0, 4.0])
    grid = np.array([-0.005, 0.0, 0.005, 0.010, 0.015, 0.1, 0.2])
    got = sample_and_hold(t_log, v, grid, stale_after=0.05)
    np.testing.assert_array_equal(got, [np.nan, 1.0, 2.0, 2.0, 3.0, np.nan, 4.0])


def test_cli_writes_csv_and_png(sim_run, tmp_path):
    _, path = sim_run
    out = runner.invoke(app, ["replay", str(path), "--controller", "mpc-esc", "--scenario",
                              SCENARIO, "--out", str(tmp_path / "o")])
    assert out.exit_code == 0, out.output
    df = pd.read_csv(tmp_path / "o" / "replay.csv")
    assert list(df.columns[:6]) == ["t", "motor_torque_cmd", "ctrl_active", "kappa_ref",
                                    "kappa_hat", "vx_est"]
    assert "ctrl_vx_var" in df.columns and "logged_motor_torque_cmd" in df.columns
    assert (tmp_path / "o" / "replay.png").stat().st_size > 10_000


@pytest.fixture(scope="module")
def in_wheel_run(request, tmp_path_factory):
    """1.5 s of the four-in-wheel-motor car's braking, and its result.csv."""
    from wheelslip.sim.runner import simulate

    cfg = load_config(request.config.rootpath / "examples" / "fs_4wd_car.toml")
    res = simulate(SCENARIO, controller="mpc-esc", config=cfg, duration=1.5)
    path = tmp_path_factory.mktemp("in_wheel") / "result.csv"
    res.to_csv(path)
    return cfg, res, path


def test_a_multi_motor_log_replays_through_a_stack_per_motor(in_wheel_run):
    """Each motor's command and estimate come back as simulate recorded them (its coordinator,
    its shared speed estimate); the first columns are the first motor's."""
    cfg, res, path = in_wheel_run
    rep = replay(path, "mpc-esc", cfg, scenario=SCENARIO)
    c = rep.columns
    motors = res.meta["motors"]
    assert len(motors) == 4
    for m in motors:
        assert np.max(np.abs(c[f"ctrl_{m}_torque_cmd"] - res[f"ctrl_{m}_torque_cmd"])) <= 1e-9
        np.testing.assert_array_equal(c[f"ctrl_{m}_kappa_hat"], res[f"ctrl_{m}_kappa_hat"])
        assert c[f"ctrl_{m}_active"].max() == 1.0  # every motor's stack took over
    first = next(iter(motors))
    np.testing.assert_array_equal(c["kappa_hat"], res[f"ctrl_{first}_kappa_hat"])
    np.testing.assert_array_equal(c["vx_est"], res["vx_est"])


def test_a_multi_motor_log_through_an_fmu_is_one_line(in_wheel_run, tmp_path):
    cfg, _, path = in_wheel_run
    fmu = tmp_path / "x.fmu"
    fmu.write_bytes(b"")  # refused for the car before it is read
    r = runner.invoke(app, ["replay", str(path), "--controller", f"fmu:{fmu}", "--config",
                            "examples/fs_4wd_car.toml", "--out", str(tmp_path)])
    assert r.exit_code == 2 and r.output.count("\n") == 1 and "built-in stack per motor" in \
        r.output, r.output
