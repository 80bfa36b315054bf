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

Prints Markdown to paste into the README. docs/speed.md's table from one or more ``wheelslip
bench --json`` outputs (a range where they differ)::

    wheelslip bench --json --commands > b1.json; wheelslip bench --json --commands > b2.json
    python benchmarks/readme_tables.py --bench b1.json --bench b2.json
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
    "cycles: `paper-esc-cycles`, the largest overshoot over all activations / slip RMS / the ESC's "
    "event-end error\nfrom the 5th event; tuning, braking: overshoot / slip RMS; launch: time to "
    "the reference; cap: the stability\nlayer's smallest torque cap in `step-steer` and the tuning "
    "corner. Multi-motor cars (`fs_4wd_car.toml`,\n`gt_axle_car.toml`) run a stack per motor in "
    "the Python loop, not yet within every target (docs/controllers.md).")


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
    cyc_lost, cyc_runs = lost_per_controller(sweeps["cycles_hard"])["mpc-esc"]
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
        f"{within:.0f} % of the {len(ends)} with five events, {cyc_lost} of {cyc_runs} cars lost."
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


#: docs/speed.md's rows: bench figure, what it measures, its format, the target.
SPEED_ROWS = (
    ("plant_realtime_factor", "full plant, 2.5 ms RK4 step, stepped from Python", "{:.0f}x",
     ">= 400x"),
    ("closed_loop_realtime_factor", "paper-esc-cycles, mpc-esc, a whole recorded run on the "
     "compiled loop, its set-up included", "{:.0f}x", ">= 1000x"),
    ("closed_loop_realtime_factor_pid_smc", "the same with pid-smc", "{:.0f}x", ">= 1000x"),
    ("closed_loop_realtime_factor_in_wheel", "the same on `examples/fs_4wd_car.toml`: four "
     "in-wheel motors, a C library per motor under the compiled coordinator", "{:.0f}x", ""),
    ("closed_loop_in_wheel_vs_one_motor", "the in-wheel figure over `closed_loop_realtime_factor`, "
     "one run", "{:.2f}", ">= 0.5"),
    ("closed_loop_us_per_period", "one 5 ms period of the compiled loop itself (a 40 s run "
     "less a 10 s one)", "{:.2f} us", ""),
    ("closed_loop_floor_us", "the period's 32 tire evaluations at `tire_evals_per_s`", "{:.2f} us",
     ""),
    ("closed_loop_vs_floor", "the two above, one run", "{:.2f}", "<= 1.25"),
    ("tire_evals_per_s", "MF 5.2 combined Fx + Fy, the numba kernel", "{:,.0f}", ">= 10 M"),
    ("tire_evals_per_s_mf61", "MF 6.1, the same loop", "{:,.0f}", ">= 10 M"),
    ("tire_api_evals_per_s", "`tire.forces(fz, kappa, alpha)` on 1e6 points (Fx, Fy, My, the "
     "array handling included)", "{:,.0f}", ">= 5 M"),
    ("tire_numpy_evals_per_s", "the same MF 5.2 equations as whole-array numpy "
     "(`bench.numpy_mf52_forces`, a yardstick)", "{:,.0f}", ""),
    ("tire_api_vs_numpy", "the two above, measured in turn in one run", "{:.2f}", ">= 3"),
    ("mpc_gain_ms_N1450", "Riccati recursion, N = 1450", "{:.1f} ms", "well under 50 ms"),
    ("controller_step_us", "Python MPC + ESC step (estimator, stability layer, plausibility, "
     "diagnosis, actuator model)", "{:.1f} us", "< 5 us"),
    ("controller_step_us_pid_smc", "the same for pid-smc", "{:.1f} us", ""),
    ("c_step_ns", "exported C controller step (mpc-esc, double, active)", "{:.0f} ns",
     "< 100 ns"),
    ("fmu_step_ns", "the exported FMU's step from a C master", "{:.0f} ns", ""),
    ("sweep_runs_per_s", "tuning-manoeuvre runs with metrics, all cores", "{:.0f}", ">= 40"),
)


#: docs/speed.md's "Waiting for a command" rows (``bench --json --commands``): figure, the
#: command, the target on the idle machine.
WAIT_ROWS = (
    ("wait_import_s", '`python -c "import wheelslip"`', "<= 0.3 s"),
    ("wait_simulate_s", "`wheelslip simulate paper-braking-mu-drop --controller mpc-esc`",
     "<= 1.5 s"),
    ("wait_simulate_no_plots_s", "the same with `--no-plots`", "<= 0.7 s"),
    ("wait_tire_report_s", "`wheelslip tire report default`", "<= 1.5 s"),
    ("wait_reproduce_s", "`wheelslip reproduce --out results` (its two tunings side by side on "
     "the two cores)", "<= 10 s"),
)


def wait_table(benches: list[dict]) -> str | None:
    """docs/speed.md's "Waiting for a command" table (None: no run measured the commands)."""
    rows = ["| command | measured | target (idle machine) |", "|---|---|---|"]
    for key, what, target in WAIT_ROWS:
        vals = sorted(b[key] for b in benches if b.get(key) is not None)
        if not vals:
            return None
        span = f"{vals[0]:.2f} s" if f"{vals[0]:.2f}" == f"{vals[-1]:.2f}" else \
            f"{vals[0]:.2f} - {vals[-1]:.2f} s"
        rows.append(f"| {what} | {span} | {target} |")
    return "\n".join(rows)


def speed_table(benches: list[dict]) -> str:
    """docs/speed.md's table: each figure's value (min-max over ``benches``)."""
    rows = ["| figure | what | measured | target |", "|---|---|---|---|"]
    for key, what, fmt, target in SPEED_ROWS:
        vals = sorted(b[key] for b in benches if b.get(key) is not None)
        if not vals:
            measured = "-"
        elif fmt.format(vals[0]) == fmt.format(vals[-1]):
            measured = fmt.format(vals[0])
        else:
            measured = f"{fmt.format(vals[0])} - {fmt.format(vals[-1])}"
        rows.append(f"| `{key}` | {what} | {measured} | {target} |")
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--bench", action="append", default=[],
                    help="`wheelslip bench --json` output: print docs/speed.md's table")
    ap.add_argument("--cars", help="any_car.py --json output")
    ap.add_argument("--sweep", action="append", default=[], help="CAR.toml=SWEEP_OUT_DIR")
    ap.add_argument("--summary", help="reproduce's summary.json: print the results table too")
    ap.add_argument("--results-sweep", action="append", default=[],
                    help="NAME=SWEEP_OUT_DIR for the results table (friction, friction-paper, "
                         "hard, harder, cycles_hard)")
    a = ap.parse_args()
    if a.bench:
        benches = [json.loads(Path(f).read_text()) for f in a.bench]
        kernels = {b.get("kernels_ahead_of_time") for b in benches}
        how = {frozenset({True}): ", the kernels built ahead of time",
               frozenset({False}): ", the kernels compiled by numba"}.get(frozenset(kernels), "")
        print(f"Measured on one core of {machine()}, {len(benches)} run(s) of "
              f"`wheelslip bench --json`{how}:\n")
        print(speed_table(benches))
        if (wait := wait_table(benches)) is not None:
            print("\nWhole-process wall time (`wheelslip bench --json --commands`, medians):\n")
            print(wait)
        if not a.cars:
            return
    if not a.cars:
        ap.error("--cars is required (or --bench alone)")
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
