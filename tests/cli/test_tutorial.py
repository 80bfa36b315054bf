"""examples/tutorial.py runs start to end, as the README promises."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

TUTORIAL = Path(__file__).resolve().parents[2] / "examples" / "tutorial.py"


def test_the_tutorial_runs_every_step(tmp_path):
    res = subprocess.run([sys.executable, str(TUTORIAL), str(tmp_path / "out")], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    steps = [ln.split(".")[0] for ln in res.stdout.splitlines() if ln[:2] in ("1.", "2.", "3.",
                                                                           "4.", "5.")]
    assert steps == ["1", "2", "3", "4", "5"], res.stdout
    out = tmp_path / "out"
    assert (out / "launch-none" / "slips.png").stat().st_size > 10_000
    assert (out / "tuning" / "best.toml").is_file()
    assert (out / "ecu" / "wheelslip_ctrl.h").is_file()
    assert "LOST CONTROL" in res.stdout  # the uncontrolled braking locks the wheels
