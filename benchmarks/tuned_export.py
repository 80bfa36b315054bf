"""The team's chain on a car, measured: ``tune --oracle engineer`` (P, Q, N and the ESC gain) ->
``tune-export`` (the built-in verification) -> the car's robustness sweep on the exported
configuration against the defaults (``tune-export --verify-sweep``, the same cars, roads and
noise on both sides).

    python benchmarks/tuned_export.py --config examples/gt_car.toml \
        --sweep examples/sweep_gt.toml --seeds 0 1 2 --out /tmp/tuned --json tuned.json

Each seed runs once per manoeuvre set (``--set NAME=SCENARIO,SCENARIO``; default the tuning
manoeuvre with the braking, the tuning manoeuvre with the cycles, and all three). Prints a
Markdown table (docs/tuning.md "Tuned and exported"); a second call resumes every session and
every sweep from the files in ``--out``; ``--table A.json B.json`` prints the table of several
cars' ``--json`` files.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

PARAMS = ["controller.mpc.P=1:1000:log", "controller.mpc.Q=1:1000:log",
          "controller.mpc.N=10:2000:int", "controller.esc.normalised_gain=0.1:3:log"]
SETS = {
    "tuning+braking": ["paper-tuning-manoeuvre", "paper-braking-mu-drop"],
    "tuning+cycles": ["paper-tuning-manoeuvre", "paper-esc-cycles"],
    "all three": ["paper-tuning-manoeuvre", "paper-braking-mu-drop", "paper-esc-cycles"],
}


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "wheelslip", *args], capture_output=True,
                          text=True)


def _verdict(out: Path) -> dict:
    v = json.loads((out / "verification.json").read_text())
    return {"passed": v["passed"], "refused": v["refused"],
            "lost": (v["tuned"]["lost"], v["defaults"]["lost"], v["tuned"]["runs"]),
            "optimal_slip_error": (v["tuned"]["optimal_slip_error"],
                                   v["defaults"]["optimal_slip_error"]),
            "slip_rms_error": (v["tuned"]["slip_rms_error"], v["defaults"]["slip_rms_error"]),
            "median_ratio": {k: p.get("median_ratio") for k, p in v["paired"].items()}}


def chain(config: str, sweep: str, scenarios: list[str], seed: int, out: Path) -> dict:
    """One tuning, its export and the car's sweep on it; the figures of each step."""
    out.mkdir(parents=True, exist_ok=True)
    session = out / "session.sqlite"
    args = ["tune", "--oracle", "engineer", "--iterations", "30", "--seed", str(seed),
            "--session", str(session), "--no-open", *(["--config", config] if config else [])]
    for p in PARAMS:
        args += ["--param", p]
    for sc in scenarios:
        args += ["--scenario", sc]
    r = _cli(*args)
    if r.returncode:
        raise SystemExit(f"tune (seed {seed}): {r.stdout}{r.stderr}")
    row: dict = {"seed": seed, "scenarios": scenarios}
    exported = out / "export"
    r = _cli("tune-export", str(session), "--out", str(exported))
    row["export"] = _verdict(exported)
    best = json.loads((exported / "session.json").read_text())["best"]
    row["best"] = best
    r = _cli("tune-export", str(session), "--out", str(out / "sweep"), "--verify-sweep", sweep)
    row["sweep"] = _verdict(out / "sweep")
    return row


def _pp(v) -> str:
    return "-" if v is None else f"{100 * v:.3f}"


def _ratio(verdict: dict, label: str) -> str:
    v = verdict.get("median_ratio", {}).get(label)
    return "-" if v is None else f"{v:.3f}"


def table(rows: list[dict]) -> str:
    head = ("| car | manoeuvres | seed | P, Q, N, gain | built-in verification | car's sweep: "
            "lost tuned / defaults | optimal-slip error (pp) | slip RMS (pp) | run for run: "
            "median ratio, optimal-slip error / slip RMS |\n"
            "|---|---|---|---|---|---|---|---|---|\n")
    lines = []
    for r in rows:
        b = r["best"]
        vals = ", ".join(f"{b[k]:.4g}" for k in ("P", "Q", "N",
                                                  "controller.esc.normalised_gain"))
        e, s = r["export"], r["sweep"]
        verdict = "passed" if e["passed"] else "refused"
        lines.append(
            f"| {r.get('car', '')} | {r['set']} | {r['seed']} | {vals} | {verdict} | "
            f"{s['lost'][0]} / {s['lost'][1]} "
            f"of {s['lost'][2]} | {_pp(s['optimal_slip_error'][0])} / "
            f"{_pp(s['optimal_slip_error'][1])} | {_pp(s['slip_rms_error'][0])} / "
            f"{_pp(s['slip_rms_error'][1])} | {_ratio(s, 'optimal-slip error')} / "
            f"{_ratio(s, 'slip RMS error')} |")
    return head + "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default="", help="the car (default: the package's car)")
    ap.add_argument("--sweep", help="the car's robustness sweep file")
    ap.add_argument("--table", nargs="+", default=None,
                    help="only print the table of earlier --json files, one after the other")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--set", action="append", default=None,
                    help="NAME=SCENARIO,SCENARIO (repeatable; default three sets)")
    ap.add_argument("--out")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    if a.table:
        print(table([r for f in a.table for r in json.loads(Path(f).read_text())]))
        return
    if not a.sweep or not a.out:
        ap.error("--sweep and --out are required to run the chain")
    sets = SETS if a.set is None else {
        n: v.split(",") for n, v in (s.split("=", 1) for s in a.set)}
    config = str(Path(a.config).resolve()) if a.config else ""
    sweep = str(Path(a.sweep).resolve())
    rows = []
    for name, scenarios in sets.items():
        for seed in a.seeds:
            out = Path(a.out) / name.replace(" ", "_").replace("+", "_") / f"seed{seed}"
            row = chain(config, sweep, scenarios, seed, out)
            rows.append({"car": Path(config).name if config else "default", "set": name, **row})
            print(f"{name} seed {seed}: export {'passed' if row['export']['passed'] else 'refused'}"
                  f", sweep {'passed' if row['sweep']['passed'] else 'refused'}", flush=True)
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=2) + "\n")
    print(table(rows))


if __name__ == "__main__":
    main()
