"""Running sweeps: process pool == Dask LocalCluster, failures recorded without stopping, resume
after SIGKILL with no run lost or run twice, report written."""

from __future__ import annotations

import concurrent.futures as cf
import copy
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.errors import SimulationDiverged
from wheelslip.sweep import (
    RunStore,
    load_sweep,
    parse_sweep,
    plan_runs,
    run_sweep,
    write_report,
    write_run_config,
)
from wheelslip.sweep import runs as runs_mod
from wheelslip.sweep.report import rerun_command

from .conftest import SMALL, write_sweep


def _results(out: Path) -> dict[str, tuple]:
    with RunStore(out / "runs.sqlite") as st:
        rows = st.rows()
    return {r["key"]: (r["controller"], r["status"], r["error"], r["metrics"]) for r in rows}


def test_process_pool_and_dask_give_identical_results(tmp_path: Path) -> None:
    distributed = pytest.importorskip("dask.distributed")
    spec = parse_sweep(SMALL)
    calls: list[tuple[int, int, int]] = []
    a = run_sweep(spec, tmp_path / "pool", workers=2, progress=lambda *x: calls.append(x))
    assert (a.total, a.skipped, a.executed, a.failed) == (8, 0, 8, 0)
    assert calls[0] == (0, 8, 0) and calls[-1] == (8, 8, 0)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        b = run_sweep(spec, tmp_path / "dask", scheduler=cluster.scheduler_address)
    assert b.executed == 8
    ra, rb = _results(tmp_path / "pool"), _results(tmp_path / "dask")
    assert set(ra) == {r.key for r in plan_runs(spec)}
    assert ra == rb  # same keys, statuses and metrics, bit for bit
    assert all(v[1] == "ok" and v[3]["slip_rms_error"] > 0 for v in ra.values())
    # a second run of the same sweep runs nothing
    c = run_sweep(spec, tmp_path / "pool", workers=1)
    assert (c.skipped, c.executed) == (8, 0)


def test_failures_recorded_and_sweep_goes_on(tmp_path: Path, monkeypatch) -> None:
    real = runs_mod.simulate_run

    def flaky(run):
        if run.params["road.mu"] == 0.3 and run.controller == "pid-smc":
            raise SimulationDiverged("t = 1.000 s: state vx = nan (expected finite)")
        if run.params["road.mu"] == 0.3:
            raise RuntimeError("boom")
        return real(run)

    monkeypatch.setattr(runs_mod, "simulate_run", flaky)
    spec = parse_sweep(SMALL)
    with cf.ThreadPoolExecutor(2) as ex:
        st = run_sweep(spec, tmp_path, executor=ex, workers=2)
    assert (st.executed, st.failed) == (8, 4)
    rows = _results(tmp_path)
    status = sorted(v[1] for v in rows.values())
    assert status == ["diverged"] * 2 + ["failed"] * 2 + ["ok"] * 4
    assert {v[2] for v in rows.values() if v[1] == "failed"} == {"RuntimeError: boom"}
    assert all("state vx = nan" in v[2] for v in rows.values() if v[1] == "diverged")
    report = write_report(spec, tmp_path).read_text()
    assert "RuntimeError: boom" in report and "4 ok, 2 diverged, 2 failed" in report
    # failed runs are finished runs: skipped on a re-run unless asked to retry
    monkeypatch.setattr(runs_mod, "simulate_run", real)
    with cf.ThreadPoolExecutor(1) as ex:
        assert run_sweep(spec, tmp_path, executor=ex).executed == 0
        again = run_sweep(spec, tmp_path, executor=ex, retry_failed=True)
    assert (again.skipped, again.executed, again.failed) == (4, 4, 0)
    assert all(v[1] == "ok" for v in _results(tmp_path).values())


class _BrokenFutures(cf.ThreadPoolExecutor):
    """Executor whose task futures fail for odd mu draws (as a Dask worker lost with its task)."""

    def submit(self, fn, run):  # type: ignore[override]
        if run.params["road.mu"] == 0.3:
            f: cf.Future = cf.Future()
            f.set_exception(ConnectionError("worker lost"))
            return f
        return super().submit(fn, run)


def test_executor_errors_recorded(tmp_path: Path) -> None:
    with _BrokenFutures(1) as ex:
        st = run_sweep(parse_sweep(SMALL), tmp_path, executor=ex)
    assert (st.executed, st.failed) == (8, 4)
    errs = {v[2] for v in _results(tmp_path).values() if v[1] != "ok"}
    assert errs == {"executor: ConnectionError: worker lost"}


def test_killed_sweep_resumes_with_no_run_lost_or_run_twice(tmp_path: Path) -> None:
    d = copy.deepcopy(SMALL)
    d["sweep"]["duration"] = 4.0
    d["sweep"]["samples"] = 20
    d["sweep"]["controllers"] = ["mpc-esc"]
    f = write_sweep(tmp_path / "kill.toml", d)  # 2 x 20 = 40 runs
    out = tmp_path / "out"
    code = (f"from wheelslip.sweep import load_sweep, run_sweep; "
            f"run_sweep(load_sweep({str(f)!r}), {str(out)!r}, workers=1)")
    proc = subprocess.Popen([sys.executable, "-c", code], start_new_session=True)
    db = out / "runs.sqlite"
    n_before = 0
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and proc.poll() is None:
            if db.exists():
                try:
                    with sqlite3.connect(db, timeout=5.0) as con:
                        n_before = con.execute("SELECT count(*) FROM runs").fetchone()[0]
                except sqlite3.OperationalError:  # table not created yet
                    n_before = 0
                if n_before >= 5:
                    break
            time.sleep(0.01)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker process
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    with sqlite3.connect(db) as con:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        stored = con.execute("SELECT count(*) FROM runs").fetchone()[0]
    assert 5 <= stored < 40, "the sweep was not killed midway"

    spec = load_sweep(f)
    st = run_sweep(spec, out, workers=1)
    assert (st.total, st.skipped, st.executed, st.failed) == (40, stored, 40 - stored, 0)
    with sqlite3.connect(db) as con:
        keys = [k for (k,) in con.execute("SELECT key FROM runs")]
    assert sorted(keys) == sorted(r.key for r in plan_runs(spec))  # each exactly once


def test_cli_report_and_rerun_commands(tmp_path: Path) -> None:
    d = copy.deepcopy(SMALL)
    d["parameters"]["faults.wheel_dropout_prob"] = {"values": [0.0, 0.05]}
    f = write_sweep(tmp_path / "s.toml", d)  # 16 runs, half with dropouts
    out = tmp_path / "out"
    runner = CliRunner()
    res = runner.invoke(app, ["sweep", str(f), "--out", str(out), "--workers", "2"])
    assert res.exit_code == 0, res.output
    assert "16 runs: 0 already stored, 16 run (0 failed)" in res.output
    report = (out / "report.md").read_text()
    for c in ("mpc-esc", "pid-smc"):
        assert f"### `{c}`: 8 ok, 0 failed or diverged" in report
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == ["distributions.png", "vs_faults.wheel_dropout_prob.png", "vs_road.mu.png",
                    "vs_tire.LKX.png"]
    assert all((out / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    cmds = [ln for ln in report.splitlines() if ln.startswith("wheelslip ")]
    assert len(cmds) >= 6  # a worst case per controller and metric present
    stored = {k: v[3] for k, v in _results(out).items()}
    # the report's first command, and the command of one clean and one faulty run
    spec = load_sweep(f)
    runs = plan_runs(spec)
    clean = next(r for r in runs if not r.faults.active)
    faulty = next(r for r in runs if r.faults.active)
    write_run_config(clean, out / "runs" / f"{clean.key}.toml")
    checks = [cmds[0], rerun_command(spec, clean, out), rerun_command(spec, faulty, out)]
    assert checks[1].startswith("wheelslip simulate") and checks[2].startswith("wheelslip sweep")
    for cmd in checks:
        kind = " ".join(cmd.split()[:2])
        argv = cmd.split()[1:]
        r = runner.invoke(app, [*argv, "--no-plots"] if kind.endswith("simulate") else argv)
        assert r.exit_code == 0, r.output
        key = argv[argv.index("--rerun") + 1] if "--rerun" in argv else Path(
            argv[argv.index("--config") + 1]).stem
        metrics = json.loads((out / "rerun" / key / "metrics.json").read_text())
        assert metrics == stored[key]  # the printed command re-simulates the stored run


def test_cli_local_dask_cluster(tmp_path: Path, monkeypatch) -> None:
    pytest.importorskip("dask.distributed")
    d = copy.deepcopy(SMALL)
    d["sweep"]["controllers"] = ["pid"]
    f = write_sweep(tmp_path / "s.toml", d)
    res = CliRunner().invoke(app, ["sweep", str(f), "--out", str(tmp_path / "o"),
                                   "--scheduler", "local", "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert "4 runs: 0 already stored, 4 run (0 failed)" in res.output
    monkeypatch.setattr("wheelslip.sweep.execute.CONNECT_TIMEOUT", "0.5s")
    bad = CliRunner().invoke(app, ["sweep", str(f), "--out", str(tmp_path / "p"),
                                   "--scheduler", "tcp://127.0.0.1:1"])
    assert bad.exit_code == 2 and "cannot reach a Dask scheduler" in bad.output


def test_a_grid_of_tables_is_one_category_per_entry_whatever_the_key_order():
    """The fault campaign's grid: the sweep file's tables (kind first) and the stored runs'
    (keys sorted) are the same 14 entries on the x axis, in the file's order."""
    from wheelslip.sweep.report import categories

    order = [{"kind": "stuck", "channel": "omega_RL"}, {"kind": "zero", "channel": "omega_RL"},
             {"kind": "offset", "channel": "ax", "value": 2.0}]
    stored = [{"channel": "omega_RL", "kind": "zero"}, {"channel": "ax", "kind": "offset",
                                                         "value": 2.0},
              {"channel": "omega_RL", "kind": "stuck"}]
    cats = categories(stored, order)
    assert len(cats) == 3 and cats.index(categories([stored[1]])[0]) == 2
    assert categories(stored + [{"kind": "sign", "channel": "omega_RL"}], order)[3] == (
        '{"channel": "omega_RL", "kind": "sign"}')
