"""Hashes of a tree's results, for "the change changes no result" checks: every recorded channel
and the scalar metrics of 5 cars x 5 manoeuvres x 4 stacks (``ws.simulate``, seed 3; the cycles
cut to 30 s), and every file of ``export-c --dbc`` for 4 controllers x 2 cars. Run it on each
tree and diff the outputs::

    PYTHONPATH=OLD/src python benchmarks/result_hashes.py old.txt
    PYTHONPATH=NEW/src python benchmarks/result_hashes.py new.txt
    diff old.txt new.txt

About a minute on the 2-core machine."""

from __future__ import annotations

import hashlib
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

import wheelslip as ws

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
CARS = {"default": None, "gt": "gt_car.toml", "fs": "fs_car.toml", "light": "light_car.toml",
        "heavy": "heavy_car.toml"}
#: manoeuvre -> duration override (s; None: its own)
MANOEUVRES = {"launch": None, "paper-braking-mu-drop": None, "paper-esc-cycles": 30.0,
              "paper-tuning-manoeuvre": None, "step-steer": None}
STACKS = ("mpc-esc", "pid-smc", "mpc", "mpc-esc-paper")
C_CONTROLLERS = ("mpc-esc", "mpc", "pid-smc", "pid")


def run_hash(res) -> str:
    """SHA-256 (16 hex digits) of every channel's bytes and the scalar metrics."""
    h = hashlib.sha256()
    for k in sorted(res.channels):
        h.update(k.encode())
        h.update(np.ascontiguousarray(res.channels[k]).tobytes())
    m = ws.compute_metrics(res)
    h.update(repr(sorted((k, v) for k, v in m.items()
                         if not isinstance(v, list | dict))).encode())
    return h.hexdigest()[:16]


def main(out_path: str) -> None:
    warnings.simplefilter("ignore")
    with open(out_path, "w") as out:
        for car, file in CARS.items():
            cfg = None if file is None else ws.load_config(EXAMPLES / file)
            for sc, duration in MANOEUVRES.items():
                for stack in STACKS:
                    try:
                        res = ws.simulate(sc, controller=stack, config=cfg, seed=3,
                                          duration=duration)
                        line = f"sim {car} {sc} {stack} {run_hash(res)}"
                    except Exception as err:  # noqa: BLE001 - the failure is the result
                        line = f"sim {car} {sc} {stack} FAIL {type(err).__name__}: {err}"
                    print(line, file=out, flush=True)
        for car in ("default", "gt"):
            for c in C_CONTROLLERS:
                with tempfile.TemporaryDirectory() as d:
                    cmd = [sys.executable, "-m", "wheelslip", "export-c", "--out", f"{d}/c",
                           "--controller", c, "--dbc"]
                    if CARS[car]:
                        cmd += ["--config", str(EXAMPLES / CARS[car])]
                    p = subprocess.run(cmd, capture_output=True, text=True)
                    if p.returncode:
                        print(f"c {car} {c} FAIL {p.stderr.strip()[-200:]}", file=out)
                        continue
                    for f in sorted(Path(d, "c").rglob("*")):
                        if f.is_file():
                            digest = hashlib.sha256(f.read_bytes()).hexdigest()[:16]
                            print(f"c {car} {c} {f.relative_to(d)} {digest}", file=out)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "result_hashes.txt")
