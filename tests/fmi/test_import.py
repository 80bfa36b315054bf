"""FMU controllers run through wheelslip: simulate (same metrics as the built-in controller),
the channel map, the controller checker, a sweep on the process pool, replay and SIL, and every
broken FMU as one line with exit 2 (a failed run in a sweep)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import wheelslip as ws
from wheelslip.cli import app
from wheelslip.errors import FmuError
from wheelslip.fmi.channel_map import FmuVar, build_map
from wheelslip.fmi.export import build_fmu, generate_fmu, pack_fmu
from wheelslip.setup import controller_config_for
from wheelslip.setup.config import load_config
from wheelslip.sweep import load_sweep, run_sweep
from wheelslip.sweep.store import RunStore

from .conftest import edit_description

runner = CliRunner()
EXAMPLE_MAP = Path(__file__).resolve().parents[2] / "examples" / "fmu_map.toml"


def _cli(*args: str):
    return runner.invoke(app, list(args))


def test_simulate_with_the_fmu_gives_the_metrics_of_mpc_esc(fmu, tmp_path):
    """The CLI with the written-out example map and the compiled loop's C library agree."""
    path = fmu("mpc-esc")
    a = _cli("simulate", "paper-braking-mu-drop", "--controller", f"fmu:{path}", "--map",
             str(EXAMPLE_MAP), "--out", str(tmp_path / "fmu"), "--no-plots")
    assert a.exit_code == 0, a.output
    ref = ws.simulate("paper-braking-mu-drop", controller="mpc-esc", backend="compiled")
    m_ref = ws.compute_metrics(ref, load_config())
    m = json.loads((tmp_path / "fmu" / "metrics.json").read_text())
    assert m == json.loads(json.dumps(m_ref, default=float))
    assert m["lost_control"] is False and m["kappa_hat_final"] is not None


def test_the_fmu_controller_records_what_the_c_library_records(fmu):
    ref = ws.simulate("paper-braking-mu-drop", controller="mpc-esc", backend="compiled",
                      duration=3.0)
    res = ws.simulate("paper-braking-mu-drop", controller=f"fmu:{fmu('mpc-esc')}", duration=3.0)
    assert res.meta["stack"] == "mpc-esc" and res.meta["loop"] == "python"
    for name, v in ref.channels.items():
        assert np.array_equal(res[name], v, equal_nan=True), name


def test_make_controller_front_door_and_the_checker(fmu):
    ctrl = ws.make_controller(f"fmu:{fmu('pid-smc')}")
    assert ctrl.stack == "pid-smc"
    ws.check_controller(ctrl)  # protocol, finite torque within limits, deterministic reset


def _vars(**kinds):
    return {n: FmuVar(n, i, c, t, u) for i, (n, (c, t, u)) in enumerate(kinds.items())}


def test_the_map_converts_units_and_takes_declared_units():
    v = _vars(wRL=("input", "Real", "rpm"), req=("input", "Real", None),
              tq=("output", "Real", "N.m"), on=("output", "Boolean", None))
    import tomli_w

    text = tomli_w.dumps({"inputs": {"meas_omega_RL": "wRL",
                                     "torque_request": {"name": "req", "scale": 0.1}},
                          "outputs": {"motor_torque_cmd": "tq", "ctrl_active": "on"}})
    p = Path(__file__).parent / "_map_units.toml"
    try:
        p.write_text(text)
        m = build_map(p, v, Path("x.fmu"), wheelslip_fmu=False)
    finally:
        p.unlink()
    b = {x.channel: x for x in m.inputs}
    assert b["meas_omega_RL"].gain == pytest.approx(2 * np.pi / 60)  # the FMU's declared rpm
    assert b["torque_request"].gain == 0.1
    assert [x.channel for x in m.outputs] == ["motor_torque_cmd", "ctrl_active"]


BAD_MAPS = [
    ("[inputs]\nmeas_ax = \"ax_g\"\n", "has no variable 'ax_g'"),
    ("[outputs]\nmotor_torque_cmd = \"ax\"\n", "'ax' is an input of mpc-esc.fmu, expected output"),
    ("[inputs]\nmeas_ax = { name = \"ax\", unit = \"rpm\" }\n",
     "unit: expected a unit of acceleration"),
    ("[wires]\n", "unknown section [wires]"),
    ("[parameters]\ntorque_max = \"high\"\n", "expected a Real value"),
]


@pytest.mark.parametrize("text, msg", BAD_MAPS)
def test_a_bad_map_is_one_line_and_exit_2(fmu, tmp_path, text, msg):
    cmap = tmp_path / "map.toml"
    cmap.write_text(text)
    r = _cli("simulate", "paper-braking-mu-drop", "--controller", f"fmu:{fmu('mpc-esc')}",
             "--map", str(cmap), "--out", str(tmp_path / "o"), "--duration", "0.1")
    assert r.exit_code == 2, r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and msg in lines[0], lines


def _erroring(fmu_dir: Path, at: float) -> Path:
    """An mpc-esc FMU whose doStep returns fmi2Error from ``at`` s (a corrupt build)."""
    generate_fmu(controller_config_for(load_config()), fmu_dir, controller="mpc-esc")
    src = fmu_dir / "sources" / "wheelslip_fmu.c"
    text = src.read_text()
    hook = "    if (f->dirty && ws_apply_parameters(f) != fmi2OK) {"
    src.write_text(text.replace(hook, f"    if (currentCommunicationPoint >= {at!r}) {{\n"
                                f"        ws_log(f, fmi2Error, \"injected fault\");\n"
                                f"        return fmi2Error;\n    }}\n{hook}", 1))
    build_fmu(fmu_dir)
    return pack_fmu(fmu_dir, fmu_dir.parent / "erroring.fmu")


@pytest.fixture(scope="module")
def broken(fmu, tmp_path_factory):
    """name -> (controller name, expected part of the one-line error)."""
    good = fmu("mpc-esc")
    d = tmp_path_factory.mktemp("broken")
    v3 = edit_description(good, d / "v3.fmu", r'fmiVersion="2.0"', 'fmiVersion="3.0"')
    me = edit_description(good, d / "me.fmu", r"<CoSimulation(.*?)</CoSimulation>",
                          r"<ModelExchange\1</ModelExchange>")
    err = _erroring(d / "erroring", 0.5)
    return {
        "missing": (f"fmu:{d / 'nope.fmu'}", "does not exist"),
        "version": (f"fmu:{v3}", "FMI version 3.0, expected 2.0"),
        "model-exchange": (f"fmu:{me}", "a model-exchange-only FMU, expected co-simulation"),
        "step-error": (f"fmu:{err}", "fmi2DoStep at t = 0.500 s failed"),
    }


@pytest.mark.parametrize("case", ["missing", "version", "model-exchange", "step-error"])
def test_a_broken_fmu_is_one_line_and_exit_2(broken, tmp_path, case):
    name, msg = broken[case]
    r = _cli("simulate", "paper-braking-mu-drop", "--controller", name, "--out",
             str(tmp_path / "o"), "--duration", "1.0")
    assert r.exit_code == 2, r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and msg in lines[0], lines
    if case == "step-error":
        assert "injected fault" in lines[0]  # the FMU's own log message


def test_the_step_error_through_the_api_is_an_fmu_error(broken):
    with pytest.raises(FmuError, match=r"fmi2DoStep at t = 0.500 s failed.*injected fault"):
        ws.simulate("paper-braking-mu-drop", controller=broken["step-error"][0], duration=1.0)


def test_a_sweep_runs_the_fmu_beside_mpc_esc_on_the_process_pool(fmu, broken, tmp_path):
    good = fmu("mpc-esc")
    (tmp_path / "ctrl.fmu").write_bytes(good.read_bytes())
    (tmp_path / "bad.fmu").write_bytes(Path(broken["step-error"][0][4:]).read_bytes())
    (tmp_path / "map.toml").write_text(EXAMPLE_MAP.read_text())
    (tmp_path / "sweep.toml").write_text(
        '[sweep]\nscenario = "paper-braking-mu-drop"\nduration = 1.0\nmap = "map.toml"\n'
        'controllers = ["mpc-esc", "fmu:ctrl.fmu", "fmu:bad.fmu"]\n')
    spec = load_sweep(tmp_path / "sweep.toml")
    ok_name = f"fmu:{tmp_path / 'ctrl.fmu'}?map={tmp_path / 'map.toml'}"
    assert spec.sweep.controllers[1] == ok_name
    stats = run_sweep(spec, tmp_path / "out", workers=2)
    assert (stats.total, stats.executed, stats.failed) == (3, 3, 1)
    with RunStore(tmp_path / "out" / "runs.sqlite") as store:
        rows = {r["controller"]: r for r in store.rows()}
    assert rows["mpc-esc"]["status"] == rows[ok_name]["status"] == "ok"
    assert rows[ok_name]["metrics"] == rows["mpc-esc"]["metrics"]
    bad = rows[spec.sweep.controllers[2]]
    assert bad["status"] == "failed" and "FmuError" in bad["error"]
    assert "injected fault" in bad["error"]
    report = (tmp_path / "out" / "report.md")
    from wheelslip.sweep import write_report

    write_report(spec, tmp_path / "out")
    assert "fmu:" in report.read_text()


def test_replay_and_sil_take_an_fmu(fmu, tmp_path):
    path = fmu("mpc-esc")
    sim = tmp_path / "sim"
    r = _cli("simulate", "paper-braking-mu-drop", "--controller", "mpc-esc", "--out", str(sim),
             "--duration", "1.0", "--no-plots")
    assert r.exit_code == 0, r.output
    r = _cli("replay", str(sim / "result.csv"), "--controller", f"fmu:{path}", "--out",
             str(tmp_path / "rep"))
    assert r.exit_code == 0, r.output
    import pandas as pd

    rep = pd.read_csv(tmp_path / "rep" / "replay.csv")
    assert rep["motor_torque_cmd"].abs().max() > 0
    r = _cli("sil", "paper-braking-mu-drop", "--controller", f"fmu:{path}", "--out",
             str(tmp_path / "sil"), "--duration", "1.0")
    assert r.exit_code == 0, r.output
    assert "FMU over virtual" in r.output
    import re

    d_rms = float(re.search(r"vs simulate: slip RMS error ([-+0-9.]+) pp", r.output)[1])
    assert abs(d_rms) < 0.1  # the DBC's quantisation only, as for the C library (docs/sil.md)
