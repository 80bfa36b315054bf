"""``kill PID`` (SIGTERM), SIGHUP and a killed parent leave no worker of ``wheelslip sweep``."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from .conftest import SMALL, write_sweep

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")


def _children(pid: int) -> set[int]:
    """Processes whose parent is ``pid``."""
    kids = set()
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                kids.add(int(d.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _wait(pred, timeout: float) -> bool:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if pred():
            return True
        time.sleep(0.1)
    return pred()


def _start_sweep(tmp_path: Path) -> tuple[subprocess.Popen, set[int]]:
    """A sweep of long runs on 2 workers, once both workers exist."""
    # runs long enough to be still running a second after the workers start, also with the
    # compiled loop (~1 s a run at ~700x real time; 30 s runs all finished within that second)
    spec = {**SMALL, "sweep": {**SMALL["sweep"], "duration": 600.0}}
    f = write_sweep(tmp_path / "long.toml", spec)
    proc = subprocess.Popen(
        [sys.executable, "-c", "from wheelslip.cli import app; app()", "sweep", str(f),
         "--out", str(tmp_path / "out"), "--workers", "2"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    assert _wait(lambda: len(_children(proc.pid)) >= 2, 60), "no workers started"
    time.sleep(1.0)
    kids = _children(proc.pid)
    assert proc.poll() is None
    return proc, kids


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_a_signal_stops_the_sweep_and_its_workers(tmp_path, sig):
    proc, kids = _start_sweep(tmp_path)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + sig, err
    assert err.strip().splitlines()[-1] == f"terminated by {signal.Signals(sig).name}"
    assert "Traceback" not in err
    assert _wait(lambda: not any(_alive(k) for k in kids), 10), "workers still alive"


def test_workers_exit_when_the_sweep_is_killed(tmp_path):
    proc, kids = _start_sweep(tmp_path)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=10)
    assert _wait(lambda: not any(_alive(k) for k in kids), 10), "orphaned workers still alive"


def test_the_watchdog_ends_an_orphan_without_the_kernel_signal():
    """The portable half: a worker re-parented (to init) exits by itself within a poll."""
    code = textwrap.dedent("""
        import os, time
        from wheelslip.sweep import execute as e
        e.ORPHAN_POLL_S = 0.05
        e.exit_with_parent(os.getppid())
        os.getppid = lambda: 1  # as if the sweep died and init adopted this worker
        time.sleep(5)
        print("alive")
    """)
    t0 = time.monotonic()
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    assert res.returncode == 1 and "alive" not in res.stdout, res.stderr
    assert time.monotonic() - t0 < 4.5
