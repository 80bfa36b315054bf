"""Software in the loop: the exported C controller in its own process against the simulator over
the loopback CAN bridge; lossless it matches simulate within the issue's bounds, lost and stale
frames take the bad-input and inverter fallbacks, and no process outlives the other."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import numpy as np
import pytest
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.codegen import find_compiler
from wheelslip.faults import FaultsConfig
from wheelslip.setup.config import load_config
from wheelslip.sil.run import run_sil, write_sil_outputs
from wheelslip.sil.tcpbus import TcpBus, listen
from wheelslip.sim.metrics import compute_metrics
from wheelslip.sim.runner import simulate

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler for the ECU")

SC, T = "paper-braking-mu-drop", 5.0  # the friction drop at 4 s is inside


@pytest.fixture(scope="module")
def reference():
    cfg = load_config()
    res = simulate(SC, controller="mpc-esc", config=cfg, duration=T)
    return cfg, res, compute_metrics(res, cfg)


def test_tcp_bus_carries_frames_both_ways():
    srv, port = listen()
    a = TcpBus(port=port)
    b = TcpBus(sock=srv.accept()[0])
    a.send(can.Message(arbitration_id=0x123, data=[1, 2, 3], is_extended_id=False, timestamp=1.5))
    m = b.recv(timeout=1.0)
    assert (m.arbitration_id, bytes(m.data), m.timestamp) == (0x123, b"\1\2\3", 1.5)
    assert b.recv(timeout=0.01) is None
    a.shutdown()
    with pytest.raises(can.CanOperationError):
        b.recv(timeout=1.0)
    b.shutdown()
    srv.close()


def test_lossless_sil_matches_simulate(reference, tmp_path):
    cfg, ref, mref = reference
    res, stats, wall = run_sil(SC, "mpc-esc", cfg, tmp_path, duration=T)
    m = write_sil_outputs(res, cfg, stats, wall, tmp_path)
    assert stats["frames_lost"] == 0 and stats["inverter_fallback_periods"] == 0
    assert abs(m["slip_rms_error"] - mref["slip_rms_error"]) * 100 < 0.1
    assert abs(m["overshoot_onset_pp"] - mref["overshoot_onset_pp"]) < 0.5
    # not bit-identical: the DBC's scaling quantises every signal (0.1 N m on the command)
    diff = np.abs(res["motor_torque_cmd"] - ref["motor_torque_cmd"])
    assert 0 < np.median(diff) < 2.0  # measured 0.18 N m median over the 8 s braking
    assert set(mref) <= set(json.loads((tmp_path / "metrics.json").read_text()))
    assert (tmp_path / "wheelslip_ecu.dbc").exists() and (tmp_path / "result.csv").exists()


def test_lost_frames_hold_then_hand_back_and_the_car_is_kept(reference, tmp_path):
    cfg, _, _ = reference
    res, stats, _ = run_sil(SC, "mpc-esc", cfg, tmp_path, duration=T, frame_loss=0.05,
                            bus_delay=0.005)
    m = compute_metrics(res, cfg)
    assert 0.03 < stats["frames_lost"] / stats["frames_sent"] < 0.07
    modes = res["ctrl_mode_id"]
    assert 2 in modes and 3 in modes  # hold on a lost input, then the driver, as the rules say
    assert not m["lost_control"]


def test_stale_command_frame_takes_the_inverter_to_zero_torque(reference, tmp_path):
    cfg, _, _ = reference
    res, stats, _ = run_sil(SC, "mpc-esc", cfg, tmp_path, duration=2.0, freeze_alive_at=1.0)
    after = res.t > 0.995 + 0.02 + 1e-9  # last fresh frame at 0.995 s, 20 ms inverter timeout
    assert stats["inverter_fallback_periods"] == int(after.sum())
    cmd = res["motor_torque_cmd"]
    k = int(np.flatnonzero(after)[0])
    rate = cfg.controller.limits.rate_max * cfg.simulation.ts  # N m a period
    # from the last applied torque down to 0 at the controller's rate limit, then 0
    np.testing.assert_allclose(cmd[k], np.sign(cmd[k - 1]) * max(abs(cmd[k - 1]) - rate, 0.0))
    assert np.all(np.abs(np.diff(cmd[k - 1:])) <= rate + 1e-9) and np.all(cmd[-50:] == 0.0)
    before = (res.t > 0.5) & (res.t < 1.0)  # the ECU was limiting the regenerative torque
    assert np.all(cmd[before] > res["torque_request"][before] + 50.0)
    assert not compute_metrics(res, cfg)["lost_control"]


def test_the_drivers_request_as_the_inverters_fallback(reference, tmp_path):
    cfg, _, _ = reference
    res, stats, _ = run_sil(SC, "mpc-esc", cfg, tmp_path, duration=2.0, freeze_alive_at=1.0,
                            fallback="driver")
    after = res.t > 0.995 + 0.02 + 1e-9
    assert stats["inverter_fallback_periods"] == int(after.sum())
    np.testing.assert_allclose(res["motor_torque_cmd"][after], res["torque_request"][after])


def _bus_faults(cfg, *events):
    return cfg.model_copy(update={"faults": FaultsConfig(events=list(events))})


def test_the_ecu_killed_and_restarted_mid_run_loses_no_car(reference, tmp_path):
    cfg, _, _ = reference
    kill = {"kind": "kill", "channel": "ecu", "start": 2.0, "duration": 0.5}
    res, stats, _ = run_sil(SC, "mpc-esc", _bus_faults(cfg, kill), tmp_path, duration=T)
    assert res.t.size == int(round(T / cfg.simulation.ts)) + 1  # the run finished
    assert stats["ecu_restarts"] == 1
    # dead from 2.0 s (no valid command after 20 ms: the inverter ramps to 0), back at 2.5 s
    fb = res["ctrl_inverter_fallback"] > 0
    assert np.all(fb[(res.t > 2.02 + 1e-9) & (res.t < 2.5 - 1e-9)])
    assert not fb[res.t > 2.6].any() and not fb[res.t < 2.0].any()
    assert not compute_metrics(res, cfg)["lost_control"]
    assert res.meta["sil"]["faults"][0]["kind"] == "kill"


def test_bus_faults_reject_or_lose_frames_and_the_car_is_kept(reference, tmp_path):
    cfg, _, _ = reference
    evs = [{"kind": "loss", "channel": "bus", "start": 0.5, "duration": 0.1},
           {"kind": "checksum", "channel": "bus", "start": 1.0, "duration": 0.1},
           {"kind": "alive_frozen", "channel": "bus", "start": 1.5, "duration": 0.1},
           {"kind": "bus_off", "channel": "bus", "start": 2.0, "duration": 0.1}]
    res, stats, _ = run_sil(SC, "mpc-esc", _bus_faults(cfg, *evs), tmp_path, duration=2.5)
    fb = res["ctrl_inverter_fallback"] > 0
    for e in evs:  # each window: no valid command after 20 ms, valid ones again after it
        w = (res.t > e["start"] + 0.02 + 1e-9) & (res.t < e["start"] + 0.1 - 1e-9)
        assert np.all(fb[w]), e["kind"]
        assert not fb[(res.t > e["start"] + 0.15) & (res.t < e["start"] + 0.4)].any(), e["kind"]
    assert stats["frames_corrupted"] == 20 and stats["commands_rejected"] >= 20 + 19
    # two windows (loss, bus off) of 20 periods, 6 frames a period (4 from the car, 2 back)
    assert stats["frames_lost"] == 2 * 20 * 6
    assert not fb[res.t < 0.5].any() and not compute_metrics(res, cfg)["lost_control"]


def test_cli_sil_writes_outputs_and_compares(tmp_path):
    out = CliRunner().invoke(app, ["sil", SC, "--out", str(tmp_path), "--duration", "1.0"])
    assert out.exit_code == 0, out.output
    assert "vs simulate: slip RMS error" in out.output and out.output.count("\n") == 1


@pytest.mark.parametrize("args, word", [
    (["--frame-loss", "1.5"], "--frame-loss"), (["--bus", "udp:x"], "--bus"),
    (["--controller", "none"], "--controller"), (["--bus-delay", "-1"], "--bus-delay"),
])
def test_cli_sil_bad_arguments_are_one_line(tmp_path, args, word):
    out = CliRunner().invoke(app, ["sil", SC, "--out", str(tmp_path), *args])
    assert out.exit_code == 2 and out.output.count("\n") == 1 and word in out.output


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def _start_long_sil(tmp_path):
    exe = [sys.executable, "-c", "from wheelslip.cli import app; app()"]
    p = subprocess.Popen([*exe, "sil", "paper-esc-cycles", "--out", str(tmp_path), "--no-compare"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        kids = [c for c in _children(p.pid) if "wheelslip.sil.ecu" in
                Path(f"/proc/{c}/cmdline").read_bytes().decode(errors="replace")]
        if kids and (tmp_path / "wheelslip_ecu.dbc").exists():
            time.sleep(1.0)  # running
            return p, kids[0]
        time.sleep(0.1)
    p.kill()
    pytest.fail("the ECU process did not start")


def test_kill_9_of_the_ecu_stops_the_simulator_with_one_line(tmp_path):
    p, ecu = _start_long_sil(tmp_path)
    os.kill(ecu, signal.SIGKILL)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 2
    assert err.count("\n") == 1 and "ECU" in err and "Traceback" not in err


def test_an_ecu_gone_between_connecting_and_ready_is_a_sil_error(reference, tmp_path, monkeypatch):
    """The window a kill -9 can land in under load: the ECU connected, then died before its
    first frame; the run ends with the bus named, not a traceback."""
    import wheelslip.sil.run as sil_run

    class Reset(TcpBus):
        def recv(self, timeout=None):
            raise can.CanOperationError("bus connection lost (connection reset by peer)")

    monkeypatch.setattr(sil_run, "open_bus", lambda spec, sock=None, port=None: Reset(sock=sock))
    with pytest.raises(sil_run.SilError, match="the bus to the ECU process failed"):
        run_sil(SC, "mpc-esc", reference[0], tmp_path, duration=0.1)


def test_kill_9_of_the_simulator_stops_the_ecu(tmp_path):
    p, ecu = _start_long_sil(tmp_path)
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=10)
    deadline = time.monotonic() + 10
    while _alive(ecu) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(ecu)


def _vcan() -> str | None:
    try:
        can.Bus(interface="socketcan", channel="vcan0").shutdown()
        return "vcan0"
    except Exception:  # no SocketCAN here (this machine's kernel refuses vcan)
        return None


@pytest.mark.skipif(_vcan() is None, reason="no SocketCAN vcan0 on this machine")
def test_sil_over_socketcan(reference, tmp_path):
    cfg, _, mref = reference
    res, stats, _ = run_sil(SC, "mpc-esc", cfg, tmp_path, duration=T, bus="socketcan:vcan0")
    m = compute_metrics(res, cfg)
    assert abs(m["slip_rms_error"] - mref["slip_rms_error"]) * 100 < 0.1


def test_the_bus_log_replays_through_python_to_the_c_command(reference, tmp_path):
    """The whole chain: the C controller over the bus equals the Python controller replaying the
    logged bus traffic, to the command frame's 0.1 N m scaling."""
    from wheelslip.replay import replay

    cfg, _, _ = reference
    res, _, _ = run_sil(SC, "mpc-esc", cfg, tmp_path, duration=2.0)
    rep = replay(tmp_path / "bus.log", "mpc-esc", cfg, dbc=tmp_path / "wheelslip_ecu.dbc",
                 scenario=SC)
    n = res.t.size
    assert rep.columns["t"].size == n
    np.testing.assert_allclose(rep.logged["motor_torque_cmd"], res["motor_torque_cmd"])
    diff = np.abs(rep.columns["motor_torque_cmd"] - res["motor_torque_cmd"])
    assert diff.max() <= 0.05 + 1e-9


def test_the_ecus_fault_code_comes_back_over_the_bus(reference, tmp_path):
    """A rear wheel reading 0 from 1.0 s: the C controller's fault_code, in the SlipStatus
    frame, is the run's ctrl_fault_code (WHEEL_RL named within 0.1 s, the frame's 5 ms
    included); before the onset it is 0."""
    from wheelslip.control.diagnosis import FAULT_WHEEL_RL

    cfg, _, _ = reference
    ev = {"kind": "zero", "channel": "omega_RL", "start": 1.0}
    res, _, _ = run_sil(SC, "mpc-esc", _bus_faults(cfg, ev), tmp_path, duration=1.5)
    code = res["ctrl_fault_code"]
    assert not np.any(code[res.t < 1.0])
    hit = res.t[np.nonzero(code)[0]]
    assert hit.size and hit[0] - 1.0 <= 0.1 + 0.005 + 1e-9
    assert int(code[-1]) & FAULT_WHEEL_RL


def test_a_car_with_four_motors_over_the_bus_a_frame_pair_per_motor(tmp_path):
    """The in-wheel car's export as the ECU: a command and a status frame per motor, every
    motor's torque applied by its own inverter; lossless it matches simulate, and with 5 % of
    the frames lost the car is kept."""
    cfg = load_config(Path(__file__).resolve().parents[2] / "examples" / "fs_4wd_car.toml")
    ref = simulate("paper-tuning-manoeuvre", controller="mpc-esc", config=cfg, duration=6.0)
    mref = compute_metrics(ref, cfg)
    res, stats, _ = run_sil("paper-tuning-manoeuvre", "mpc-esc", cfg, tmp_path / "a",
                            duration=6.0)
    m = compute_metrics(res, cfg)
    assert stats["frames_lost"] == 0 and stats["commands_rejected"] == 0
    for motor in ("RL", "RR", "FL", "FR"):
        assert abs(m[f"slip_rms_error_{motor}"] - mref[f"slip_rms_error_{motor}"]) * 100 < 0.1
        diff = np.abs(res[f"motor_torque_target_{motor}"] - ref[f"motor_torque_target_{motor}"])
        assert np.median(diff) < 0.2, motor  # the DBC's 0.1 N m steps
        assert res[f"ctrl_{motor}_active"].mean() > 0.2, motor
    dbc = (tmp_path / "a" / "wheelslip_ecu.dbc").read_text()
    assert all(f"TorqueCommand_{w}" in dbc for w in ("RL", "RR", "FL", "FR"))
    res, stats, _ = run_sil("paper-tuning-manoeuvre", "mpc-esc", cfg, tmp_path / "b",
                            duration=6.0, frame_loss=0.05)
    assert stats["frames_lost"] > 0
    assert not compute_metrics(res, cfg)["lost_control"]


def test_a_multi_motor_car_refuses_the_drivers_fallback_in_one_line(tmp_path):
    from wheelslip.sil.run import SilError

    cfg = load_config(Path(__file__).resolve().parents[2] / "examples" / "gt_axle_car.toml")
    with pytest.raises(SilError, match="falls back to zero torque") as e:
        run_sil(SC, "mpc-esc", cfg, tmp_path, duration=0.1, fallback="driver")
    assert "\n" not in str(e.value)
    with pytest.raises(SilError, match="an FMU takes a one-motor car") as e:
        run_sil(SC, "fmu:never.fmu", cfg, tmp_path, duration=0.1)
    assert "\n" not in str(e.value)


def test_bus_faults_reach_every_motor_s_inverter_and_the_car_is_kept(tmp_path):
    """The axle car over the bus (two motors, a frame pair each): a checksum and a frozen alive
    counter window corrupt both motors' command frames, both inverters reject them and fall back
    after 20 ms, and take valid commands again after the window."""
    cfg = load_config(Path(__file__).resolve().parents[2] / "examples" / "gt_axle_car.toml")
    evs = [{"kind": "checksum", "channel": "bus", "start": 1.0, "duration": 0.1},
           {"kind": "alive_frozen", "channel": "bus", "start": 1.5, "duration": 0.1}]
    res, stats, _ = run_sil("paper-tuning-manoeuvre", "mpc-esc", _bus_faults(cfg, *evs),
                            tmp_path, duration=2.0)
    fb = res["ctrl_inverter_fallback"] > 0
    for e in evs:
        w = (res.t > e["start"] + 0.02 + 1e-9) & (res.t < e["start"] + 0.1 - 1e-9)
        assert np.all(fb[w]), e["kind"]
        assert not fb[(res.t > e["start"] + 0.15) & (res.t < e["start"] + 0.4)].any(), e["kind"]
    assert stats["frames_corrupted"] == 2 * 20  # both motors' command frames, 20 periods
    assert stats["commands_rejected"] >= 2 * (20 + 19)
    assert not compute_metrics(res, cfg)["lost_control"]
