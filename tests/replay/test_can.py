"""The ECU's DBC (one description, loaded back with cantools) and replay of CAN logs (candump,
ASC, BLF through python-can) decoded with it."""

from __future__ import annotations

import subprocess

import cantools
import numpy as np
import pytest
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.codegen import find_compiler
from wheelslip.codegen.dbc import ECU_MESSAGES, checksum, dbc_text, log_frames, write_dbc
from wheelslip.replay import ECU_INPUTS, replay
from wheelslip.replay.inputs import OPTIONAL_ECU_INPUTS
from wheelslip.setup.config import load_config

from .conftest import SCENARIO


def test_dbc_loads_back_with_cantools_as_described(tmp_path):
    db = cantools.database.load_file(str(write_dbc(tmp_path)))
    assert {m.name for m in db.messages} == {m.name for m in ECU_MESSAGES}
    inputs = {s.name for m in db.messages if m.senders == ["Vehicle"] for s in m.signals}
    assert inputs == set(ECU_INPUTS) | set(OPTIONAL_ECU_INPUTS)
    cmd = db.get_message_by_name("TorqueCommand")
    assert cmd.cycle_time == 5 and cmd.senders == ["SlipECU"]
    sig = cmd.get_signal_by_name("motor_torque_cmd")
    assert (sig.scale, sig.unit, sig.minimum, sig.maximum) == (0.1, "N m", -3276.8, 3276.7)
    assert {"alive_counter", "checksum", "mode", "ctrl_active"} <= {s.name for s in cmd.signals}
    assert cmd.get_signal_by_name("mode").choices[3] == "fault"
    for m in ECU_MESSAGES:  # the description and the parsed DBC agree on every signal
        for s in m.signals:
            got = db.get_message_by_frame_id(m.frame_id).get_signal_by_name(s.name)
            assert (got.start, got.length, got.is_signed, got.scale) == (
                s.start, s.length, s.signed, s.scale)


def test_command_frame_checksum_and_counter_round_trip():
    db = cantools.database.load_string(dbc_text(), database_format="dbc")
    m = db.get_message_by_name("TorqueCommand")
    vals = {"motor_torque_cmd": -123.4, "ctrl_active": 1, "mode": 2, "alive_counter": 9,
            "checksum": 0}
    raw = bytearray(m.encode(vals))
    raw[7] = checksum(bytes(raw), m.frame_id)
    dec = m.decode(bytes(raw), decode_choices=False)
    assert dec["alive_counter"] == 9 and dec["checksum"] == checksum(bytes(raw), m.frame_id)
    assert dec["motor_torque_cmd"] == pytest.approx(-123.4)
    raw[0] ^= 1
    assert checksum(bytes(raw), m.frame_id) != dec["checksum"]  # a flipped bit is detected


@pytest.mark.parametrize("suffix", ["log", "asc", "blf"])
def test_can_log_replay_follows_the_run_within_quantisation(sim_run, tmp_path, suffix):
    res, _ = sim_run
    dbc = write_dbc(tmp_path)
    log = log_frames(res.t, res.channels, tmp_path / f"run.{suffix}")
    c = replay(log, "mpc-esc", load_config(), dbc=dbc, scenario=SCENARIO).columns
    assert c["t"].size == res.t.size and c["ctrl_active"].max() == 1.0
    diff = np.abs(c["motor_torque_cmd"] - res["motor_torque_cmd"])
    assert 0 < diff.max() < 5.0  # the DBC's scaling, not exact (measured: 0.98 N m max)


def test_can_log_without_dbc_is_one_line(tmp_path, sim_run):
    res, _ = sim_run
    log = log_frames(res.t[:5], res.channels, tmp_path / "x.log")
    out = CliRunner().invoke(app, ["replay", str(log), "--controller", "mpc", "--out",
                                   str(tmp_path / "o")])
    assert out.exit_code == 2 and out.output.count("\n") == 1 and "--dbc" in out.output


def test_export_c_dbc_writes_the_dbc_and_compilable_packers(tmp_path):
    out = CliRunner().invoke(app, ["export-c", "--out", str(tmp_path / "c"), "--dbc"])
    assert out.exit_code == 0, out.output
    d = tmp_path / "c"
    cantools.database.load_file(str(d / "wheelslip_ecu.dbc"))
    assert (d / "wheelslip_ecu.h").exists() and (d / "wheelslip_ecu.c").exists()
    cc = find_compiler()
    if cc is not None:
        subprocess.run([cc, "-std=c99", "-Wall", "-Werror", "-c", str(d / "wheelslip_ecu.c"),
                        "-o", str(tmp_path / "p.o")], check=True, cwd=d)


def test_an_export_is_the_same_files_every_time(tmp_path, monkeypatch):
    """Two exports of one controller are byte-identical, the generated CAN packers included
    (cantools' banner carries its version, not the time)."""
    import time

    _ctime = time.ctime
    outs = []
    for k, fake_now in enumerate((1.0e9, 1.7e9)):  # two different clocks
        monkeypatch.setattr(time, "ctime", lambda secs=None, v=fake_now: _ctime(v))
        d = tmp_path / f"c{k}"
        r = CliRunner().invoke(app, ["export-c", "--out", str(d), "--dbc"])
        assert r.exit_code == 0, r.output
        outs.append({p.relative_to(d): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()})
    assert outs[0].keys() == outs[1].keys() and len(outs[0]) >= 8
    assert [k for k in outs[0] if outs[0][k] != outs[1][k]] == []
    assert b"cantools version" in outs[0][next(k for k in outs[0] if k.name == "wheelslip_ecu.h")]


def test_the_fault_code_travels_in_the_slip_status_frame_in_python_and_c(tmp_path):
    """Every bit of fault_code (16: TORQUE the highest) packed by cantools and by the generated
    C packers into the same bytes, and unpacked back by both."""
    from wheelslip.codegen.dbc import write_c_packers
    from wheelslip.control.diagnosis import FAULTS

    db = cantools.database.load_string(dbc_text(), database_format="dbc")
    m = db.get_message_by_name("SlipStatus")
    code = sum(f.value for f in FAULTS)
    assert code == 0xFFFF
    vals = {"kappa_ref": 0.1, "kappa_hat": 0.125, "esc_enabled": 1, "fault_code": 0x8204}
    raw = m.encode(vals)
    assert m.decode(raw)["fault_code"] == 0x8204
    assert m.decode(m.encode(dict(vals, fault_code=code)))["fault_code"] == code
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler")
    write_c_packers(tmp_path)
    (tmp_path / "t.c").write_text("""#include <stdio.h>
#include "wheelslip_ecu.h"
int main(void) {
    struct wheelslip_ecu_slip_status_t s = {0}, back = {0};
    uint8_t d[8] = {0};
    s.kappa_ref = 10000;  /* raw: 0.1 / 1e-5 */
    s.kappa_hat = 12500;
    s.esc_enabled = 1;
    s.fault_code = 0x8204;
    if (wheelslip_ecu_slip_status_pack(d, &s, 8) != 8) return 1;
    if (wheelslip_ecu_slip_status_unpack(&back, d, 8) != 0) return 2;
    for (int i = 0; i < 8; i++) printf("%02x", d[i]);
    printf(" %u\\n", (unsigned)back.fault_code);
    return 0;
}
""")
    subprocess.run([cc, "-std=c99", "-Wall", "-Werror", "t.c", "wheelslip_ecu.c", "-o", "t"],
                   check=True, cwd=tmp_path)
    out = subprocess.run([str(tmp_path / "t")], capture_output=True, text=True, check=True)
    assert out.stdout.split() == [raw.hex(), str(0x8204)]
