"""The README's tables from measurements, with the machine named.

The results table from ``wheelslip reproduce``'s summary.json and the example sweeps' stores;
the example-car table from ``benchmarks/any_car.py --json`` and each car's robustness sweep
(``wheelslip sweep ... --out DIR``, read from DIR/runs.sqlite)::

    wheelslip reproduce --out results
    wheelslip sweep examples/sweep_friction.toml --out sw-friction   # and friction_paper, hard,
    #   harder, cycles_hard
    python benchmarks/any_car.py "" examples/gt_car.toml ... --json cars.json
    wheelslip sweep examples/sweep_gt.toml --out sweep-gt/            # one per car
    python benchmarks/readme_tables.py --summary results/summary.json \
        --results-sweep friction=sw-friction --results-sweep friction-paper=sw-friction-paper \
        --results-sweep hard=sw-hard --results-sweep harder=sw-harder \
        --results-sweep cycles_hard=sw-cycles --cars cars.json --sweep gt_car.toml=sweep-gt/ ...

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


def esc_end_errors(out_dir: str) -> list[float]:
    """Each mpc-esc run's worst event-end error from the 5th event (pp) in a sweep's store."""
    con = sqlite3.connect(Path(out_dir) / "runs.sqlite")
    out = []
    for ctrl, metrics in con.execute("select controller, metrics from runs"):
        v = json.loads(metrics or "{}").get("esc_event_end_error_max")
        if ctrl == "mpc-esc" and v is not None:
            out.append(100.0 * v)
    return sorted(out)


def results_table(summary: dict, sweeps: dict[str, str]) -> str:
    """The README's results table and its notes from reproduce's summary.json and the sweeps."""
    m = summary["metrics"]

    def get(run: str, key: str, scale: float = 1.0) -> float:
        return scale * m[run][key]

    def lost(name: str, ctrl: str) -> int:
        return lost_per_controller(sweeps[name])[ctrl][0]

    b = "paper-braking-mu-drop"
    cyc = "paper-esc-cycles"
    t, bt = summary["tuning"], summary["baseline_tuning"]
    pqn = t["found"]
    ends = esc_end_errors(sweeps["cycles_hard"])
    median = ends[len(ends) // 2] if len(ends) % 2 else 0.5 * sum(ends[len(ends) // 2 - 1:][:2])
    within = 100.0 * sum(e <= 0.1 for e in ends) / len(ends)
    cyc_lost = lost("cycles_hard", "mpc-esc")
    rows = [
        "| result | paper | ours |",
        "|---|---|---|",
        f"| braking, mu 0.6 -> 0.4: MPC overshoot at onset / after the drop (pp) | 0 / 2.2 | "
        f"{get(f'{b}/mpc', 'overshoot_onset_pp'):.2f} / "
        f"{get(f'{b}/mpc', 'overshoot_mu_change_pp'):.2f} (1) |",
        f"| braking, mu 0.6 -> 0.4: PID overshoot at onset / after the drop (pp) | 2.2 / 1.5 | "
        f"{get(f'{b}/pid', 'overshoot_onset_pp'):.2f} / "
        f"{get(f'{b}/pid', 'overshoot_mu_change_pp'):.2f} |",
        f"| ESC from 3 %: within 0.25 % of the 4.4 % optimum after | 2 braking + 2 accel. cycles | "
        f"event {m[f'{cyc}/mpc-esc']['esc_events_to_0p25']} "
        f"({m[f'{cyc}/mpc-esc']['esc_time_within_0p25']:.0f} s) |",
        f"| operating-slip spread, ESC vs sliding mode (2) | ESC narrower | "
        f"{100 * summary['spread']['mpc-esc']:.2f} vs "
        f"{100 * summary['spread']['pid-smc']:.2f} pp |",
        f"| 100 s ESC cycles, largest overshoot of any activation: MPC + ESC / PID + SMC | - | "
        f"{get(f'{cyc}/mpc-esc', 'overshoot_onset_pp'):.2f} / "
        f"{get(f'{cyc}/pid-smc', 'overshoot_onset_pp'):.2f} pp (3) |",
        f"| C-GLISp, 50 comparisons (virtual engineer): P, Q, N | 250, 250, 1450 | "
        f"{pqn['P']:.0f}, {pqn['Q']:.0f}, {pqn['N']:.0f} (4) |",
        f"| the baseline tuned as fairly (PID gains of `pid-smc`): oracle score | hand-set | "
        f"{bt['score']['found']:.2f} (5) |",
        f"| `examples/sweep_friction.toml`: cars lost, the paper's scheme / ours (of 144) | - | "
        f"{lost('friction-paper', 'mpc-esc')} / {lost('friction', 'mpc-esc')} |",
        f"| `examples/sweep_hard.toml`: cars lost, mpc-esc / mpc (of 144) (6) | - | "
        f"{lost('hard', 'mpc-esc')} / {lost('hard', 'mpc')} |",
        f"| `examples/sweep_harder.toml`: cars lost, mpc-esc / mpc / pid-smc (of 224) (7) | - | "
        f"{lost('harder', 'mpc-esc')} / {lost('harder', 'mpc')} / {lost('harder', 'pid-smc')} |",
        f"| `examples/sweep_cycles_hard.toml`: ESC's worst event-end error from the 5th event (8) "
        f"| - | {median:.3f} pp |",
    ]
    notes = (
        f"(1) the paper's MPC on our car: {get(f'{b}/mpc-paper', 'overshoot_first_onset_pp'):.2f}"
        f" / {get(f'{b}/mpc-paper', 'overshoot_mu_change_pp'):.2f}. (2) outside the 0.25 s after"
        f" a flip under control. (3) the paper's scheme: "
        f"{get(f'{cyc}/mpc-esc-paper', 'overshoot_onset_pp'):.1f} pp, a spike at every "
        f"regen-to-drive flip. (4) oracle score {t['score']['found']:.2f} against the paper's "
        f"{t['score']['paper']:.2f}, lower is better. (5) tuned MPC {t['score']['found']:.2f}, "
        f"hand-set PID {bt['score']['paper']:.2f}. (8) median over the runs, 0.1 pp in "
        f"{within:.0f} % of them, {cyc_lost} of {len(ends)} cars lost."
    )
    return "\n".join(rows) + "\n\n" + notes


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
    ap.add_argument("--summary", help="reproduce's summary.json: print the results table too")
    ap.add_argument("--results-sweep", action="append", default=[],
                    help="NAME=SWEEP_OUT_DIR for the results table (friction, friction-paper, "
                         "hard, harder, cycles_hard)")
    a = ap.parse_args()
    if a.summary:
        summary = json.loads(Path(a.summary).read_text())
        print(f"Results table, measured on {machine()}:\n")
        print(results_table(summary, dict(s.split("=", 1) for s in a.results_sweep)) + "\n")
    cars = json.loads(Path(a.cars).read_text())
    sweeps = dict(s.split("=", 1) for s in a.sweep)
    print(f"Measured on {machine()}, default settings, `mpc-esc`:\n")
    print(car_table(cars, sweeps))
    print("\n" + LEGEND)


if __name__ == "__main__":
    main()
