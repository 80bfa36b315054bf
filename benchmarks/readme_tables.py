"""The README's example-car tables from measurements, with the machine named: per car the
acceptance figures of ``benchmarks/any_car.py --json`` and the cars lost in each car's robustness
sweep (``wheelslip sweep ... --out DIR``, read from DIR/runs.sqlite).

    python benchmarks/any_car.py "" examples/gt_car.toml ... --json cars.json
    wheelslip sweep examples/sweep_gt.toml --out sweep-gt/     # one per car
    python benchmarks/readme_tables.py --cars cars.json --sweep gt_car.toml=sweep-gt/ ...

Prints Markdown to paste into the README.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sqlite3
from collections import Counter
from pathlib import Path


def machine() -> str:
    """CPU model, cores and Python of this machine, for the tables' caption."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}"


def lost_per_controller(out_dir: str) -> dict[str, tuple[int, int]]:
    """controller -> (cars lost, runs) of a sweep's stored runs."""
    con = sqlite3.connect(Path(out_dir) / "runs.sqlite")
    lost: Counter[str] = Counter()
    runs: Counter[str] = Counter()
    for ctrl, metrics in con.execute("select controller, metrics from runs"):
        m = json.loads(metrics or "{}")
        runs[ctrl] += 1
        lost[ctrl] += bool(m.get("lost_control"))
    return {c: (lost[c], runs[c]) for c in runs}


#: What the table's short column names mean (printed under it; lines within the README's 120).
LEGEND = (
    "cycles: `paper-esc-cycles`, the largest overshoot over all activations / slip RMS /\n"
    "the ESC's event-end error from the 5th event; tuning, braking: the tuning manoeuvre and\n"
    "the braking with a friction drop, overshoot / slip RMS; launch: time to the reference;\n"
    "cap: the stability layer's smallest torque cap in `step-steer` and the tuning corner.")


def _f(v, fmt="{:.2f}") -> str:
    return "-" if v is None else fmt.format(v)


def car_table(cars: list[dict], sweeps: dict[str, str]) -> str:
    head = ("| car | cycles (pp) | tuning (pp) | braking (pp) | launch (s) | cap "
            "| robustness sweep: cars lost |\n"
            "|---|---|---|---|---|---|---|")
    rows = [head]
    for c in cars:
        cy, tu, br = (c[k] for k in ("paper-esc-cycles", "paper-tuning-manoeuvre",
                                     "paper-braking-mu-drop"))
        name = Path(c["car"]).name if c["car"] else "default"
        sw = sweeps.get(name)
        lost = "-"
        if sw:
            per = sorted(lost_per_controller(sw).items())
            if len({r for _, (_, r) in per}) == 1:  # one run count: "mpc 2, pid 4 of 144"
                lost = ", ".join(f"{k} {n}" for k, (n, _) in per) + f" of {per[0][1][1]}"
            else:
                lost = ", ".join(f"{k} {n} of {r}" for k, (n, r) in per)
        stab = min(x for x in (tu["stability_min"], c["step-steer"]["stability_min"])
                   if x is not None)
        rows.append(
            f"| `{name}` | {_f(cy['overshoot_onset_pp'])} / {_f(cy['slip_rms_pp'])} / "
            f"{_f(cy['esc_end_max_pp'], '{:.3f}')} | {_f(tu['overshoot_onset_pp'])} / "
            f"{_f(tu['slip_rms_pp'])} | {_f(br['overshoot_onset_pp'])} / {_f(br['slip_rms_pp'])} "
            f"| {_f(c['launch'].get('t_reach_s'), '{:.3f}')} | {stab:g} | {lost} |")
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cars", required=True, help="any_car.py --json output")
    ap.add_argument("--sweep", action="append", default=[], help="CAR.toml=SWEEP_OUT_DIR")
    a = ap.parse_args()
    cars = json.loads(Path(a.cars).read_text())
    sweeps = dict(s.split("=", 1) for s in a.sweep)
    print(f"Measured on {machine()}, default settings, `mpc-esc`:\n")
    print(car_table(cars, sweeps))
    print("\n" + LEGEND)


if __name__ == "__main__":
    main()
