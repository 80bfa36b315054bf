"""The sweep report: ``DIR/report.md`` with tables per controller, failures, worst cases (each
with the one command that re-simulates it) and PNG plots (metric distributions per controller,
metric vs each swept parameter)."""

from __future__ import annotations

import json
import math
import re
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ..canvas import DPI, new_figure, run_parallel, tight_layout
from .execute import STORE_NAME
from .runs import Run, plan_runs, write_run_config
from .spec import SweepSpec
from .store import RunStore

#: (metric, label, scale to the unit shown, unit). More is worse for most, but both ends are
#: reported: a lost car can make a metric small (a spun car brakes over a short distance).
KEY_METRICS = (
    ("slip_rms_error", "slip RMS error", 100.0, "pp"),
    ("overshoot_onset_pp", "overshoot at activation", 1.0, "pp"),
    ("overshoot_mu_change_pp", "overshoot after a mu change", 1.0, "pp"),
    ("braking_distance_m", "distance while braking", 1.0, "m"),
    ("slip_energy_J", "slip energy", 1e-3, "kJ"),
    ("esc_event_end_error_max", "optimal-slip estimate error, 5th event on", 100.0, "pp"),
)
#: Failures listed in full (the rest are counted).
MAX_FAILURES = 50


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def _fmt(x: float | None, digits: int = 3) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _label(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    s = json.dumps(v) if not isinstance(v, str) else v
    return s if len(s) <= 30 else s[:27] + "..."


def rerun_command(spec: SweepSpec, run: Run, out: Path) -> str:
    """The shell command that re-simulates ``run`` (its config is in ``out/runs/<key>.toml``)."""
    if run.faults.active:  # the run's faults are not in its configuration file: the sweep's
        return f"wheelslip sweep {spec.source} --out {out} --rerun {run.key}"
    ctrl = f"'{run.controller}'" if "?" in run.controller else run.controller  # (fmu: ?map=)
    cmd = (f"wheelslip simulate {run.scenario} --controller {ctrl} "
           f"--config {out}/runs/{run.key}.toml --seed {run.seed}")
    if run.duration is not None:
        cmd += f" --duration {run.duration:g}"
    return cmd + f" --out {out}/rerun/{run.key}"


def _values(rows: list[dict[str, Any]], metric: str) -> np.ndarray:
    vals = [r["metrics"].get(metric) for r in rows]
    return np.array([v for v in vals if _is_number(v) and math.isfinite(v)], dtype=float)


def _extreme(rows: list[dict[str, Any]], metric: str, sign: float) -> dict[str, Any] | None:
    """The row with the largest (``sign`` = 1) or smallest (-1) finite value of ``metric``."""
    best = None
    for r in rows:
        v = r["metrics"].get(metric)
        if _is_number(v) and math.isfinite(v) and (
            best is None or sign * v > sign * best["metrics"][metric]
        ):
            best = r
    return best


def _lost(row: dict[str, Any]) -> bool:
    return bool(row["metrics"].get("lost_control"))


def _drivers(spec: SweepSpec, rows: list[dict[str, Any]]) -> list[str]:
    """Per swept parameter: how the lost runs differ from all runs of a controller."""
    lost = [r for r in rows if _lost(r)]
    out = []
    for name, p in spec.parameters.items():
        cats = p.values if p.kind == "values" else (p.choice if p.kind == "choice" else None)
        if cats is not None:
            parts = []
            for i, v in enumerate(cats):
                n_all = sum(r["params"].get(name) == v for r in rows)
                n_lost = sum(r["params"].get(name) == v for r in lost)
                tag = f"#{i + 1}" if not _is_number(v) else _label(v)
                parts.append(f"{tag}: {n_lost}/{n_all}")
            out.append(f"| `{name}` | lost/runs per value: {', '.join(parts)} |")
        else:
            va = [r["params"][name] for r in rows if _is_number(r["params"].get(name))]
            vl = [r["params"][name] for r in lost if _is_number(r["params"].get(name))]
            if va and vl:
                out.append(f"| `{name}` | median {_fmt(float(np.median(vl)))} in the lost runs, "
                           f"{_fmt(float(np.median(va)))} in all |")
    return out


def _plot_distributions(ok: list[dict[str, Any]], controllers: list[str], path: Path) -> bool:
    present = [m for m in KEY_METRICS if _values(ok, m[0]).size]
    if not present:
        return False
    ncol = min(3, len(present))
    nrow = -(-len(present) // ncol)
    fig = new_figure((3.4 * ncol, 3.2 * nrow))
    axes = fig.subplots(nrow, ncol, squeeze=False)
    for ax in list(axes.flat)[len(present):]:
        ax.set_visible(False)
    for ax, (m, label, scale, unit) in zip(axes.flat, present, strict=False):
        data = [_values([r for r in ok if r["controller"] == c], m) * scale for c in controllers]
        keep = [(c, d) for c, d in zip(controllers, data, strict=True) if d.size]
        ax.boxplot([d for _, d in keep], whis=(5, 95))
        ax.set_xticks(range(1, len(keep) + 1), [c for c, _ in keep], rotation=30)
        ax.set_title(label, fontsize=9)
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
    fig.suptitle("metric distributions per controller (whiskers p5-p95)", fontsize=10)
    tight_layout(fig)
    fig.savefig(path, dpi=DPI)
    return True


def _category(v: Any) -> str:
    """A non-numeric grid value as one category: a table's keys in any order are one (the run
    store sorts them, a sweep file need not)."""
    return json.dumps(v, sort_keys=True)


def categories(xs: list[Any], order: list[Any] | None = None) -> list[str]:
    """The distinct categories of values ``xs``: those of ``order`` (the sweep file's grid)
    first, in its order, then any other, sorted."""
    cats = list(dict.fromkeys(_category(v) for v in order or ()))
    return cats + sorted({_category(x) for x in xs} - set(cats))


def _plot_vs(rows: list[dict[str, Any]], param: str, controllers: list[str], path: Path,
             order: list[Any] | None = None) -> bool:
    """Each metric against ``param``; ``order`` gives the categories of a non-numeric one."""
    ok = [r for r in rows if r["status"] == "ok"]
    present = [m for m in KEY_METRICS if _values(ok, m[0]).size]
    rows = [r for r in rows if param in r["params"]]
    if not present or not rows:
        return False
    xs = [r["params"][param] for r in rows]
    numeric = all(_is_number(x) for x in xs)
    cats = categories(xs, order)

    def xval(v: Any) -> float:
        return float(v) if numeric else float(cats.index(_category(v)))

    # few distinct x values (a grid): shift the controllers apart so their points do not overlap
    ux = np.unique([xval(x) for x in xs])
    step = float(np.min(np.diff(ux))) if ux.size > 1 else 1.0
    shift = 0.12 * step if ux.size <= 12 else 0.0
    ncol = min(3, len(present))
    nrow = -(-len(present) // ncol)
    fig = new_figure((3.6 * ncol, 3.0 * nrow))
    axes = fig.subplots(nrow, ncol, squeeze=False)
    for ax, (m, label, scale, unit) in zip(axes.flat, present, strict=False):
        for i, c in enumerate(controllers):
            dx = shift * (i - 0.5 * (len(controllers) - 1))
            pts = [(xval(r["params"][param]) + dx, r["metrics"].get(m)) for r in ok
                   if r["controller"] == c and param in r["params"]]
            pts = [(x, y * scale) for x, y in pts if _is_number(y) and math.isfinite(y)]
            if pts:
                # one colour per controller in every panel, whichever have the metric
                ax.plot(*zip(*pts, strict=True), "o", ms=3, alpha=0.6, label=c, color=f"C{i}")
        bad = [xval(r["params"][param]) for r in rows if r["status"] != "ok"]
        if bad:
            ax.plot(bad, [0.02] * len(bad), "kx", ms=5, transform=ax.get_xaxis_transform(),
                    label="failed")
        if not numeric:
            ax.set_xticks(range(len(cats)), [f"#{i + 1}" for i in range(len(cats))])
        ax.set_xlabel(param if numeric else f"{param} (entry of the grid)", fontsize=8)
        ax.set_title(f"{label} ({unit})", fontsize=9)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(present):]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7)
    tight_layout(fig)
    fig.savefig(path, dpi=DPI)
    return True


def _param_text(spec: SweepSpec, name: str) -> str:
    p = spec.parameters[name]
    val = getattr(p, p.kind)
    if isinstance(val, list) and not all(_is_number(v) for v in val):
        return f"{p.kind}: " + ", ".join(f"#{i + 1} `{json.dumps(v)}`" for i, v in enumerate(val))
    return f"{p.kind} {json.dumps(list(val) if isinstance(val, tuple) else val)}"


def write_report(spec: SweepSpec, out: str | Path) -> Path:
    """Write ``out/report.md`` and its PNG plots from the runs stored in ``out/runs.sqlite``.

    Also writes ``out/runs/<key>.toml`` (the resolved configuration) for every run the report
    offers to re-simulate. Returns the path of ``report.md``.
    """
    out = Path(out)
    runs = {r.key: r for r in plan_runs(spec)}
    with RunStore(out / STORE_NAME) as store:
        rows = store.rows(set(runs))
    controllers = list(spec.sweep.controllers)
    ok = [r for r in rows if r["status"] == "ok"]
    bad = [r for r in rows if r["status"] != "ok"]
    sw = spec.sweep
    lines = [
        f"# Sweep `{spec.name}`",
        "",
        f"Scenario `{sw.scenario}`"
        + (f" (duration {sw.duration:g} s)" if sw.duration else "")
        + f", controllers {', '.join(f'`{c}`' for c in controllers)}, seed {sw.seed}.",
        f"Runs: {len(runs)} planned, {len(rows)} stored ({len(ok)} ok, "
        f"{sum(r['status'] == 'diverged' for r in bad)} diverged, "
        f"{sum(r['status'] == 'failed' for r in bad)} failed)"
        + (f", **{len(runs) - len(rows)} not run yet**" if len(rows) < len(runs) else "")
        + ".",
        "",
    ]
    if spec.parameters:
        lines += ["| parameter | varied as |", "| --- | --- |"]
        lines += [f"| `{k}` | {_param_text(spec, k)} |" for k in spec.parameters]
        if spec.random_parameters:
            lines.append(f"\nRandom parameters drawn jointly {spec.n_samples} times.")
        lines.append("")
    if spec.faults.active or any(k.startswith("faults.") for k in spec.parameters):
        lines += [f"Faults: `{json.dumps(spec.faults.model_dump())}` (injected between the "
                  "sensors and the controller, and between the controller and the motor: "
                  "docs/faults.md).", ""]

    lines += ["## Loss of control", ""]
    lines.append("A run is lost when the car spins (body sideslip beyond 15 degrees, or it "
                 "travels backwards) or a driven wheel (a rear one, or any a motor drives on a "
                 "car with more than one) stays spun up or locked (slip beyond "
                 "+-50 % for 0.2 s) above 5 m/s (`lost_control` in each run's metrics).")
    lines += ["", "| controller | runs | lost | share | spins |", "| --- | --- | --- | --- | --- |"]
    for c in controllers:
        rc = [r for r in ok if r["controller"] == c]
        n_lost = sum(_lost(r) for r in rc)
        n_spin = sum(bool(r["metrics"].get("spin")) for r in rc)
        share = f"{100.0 * n_lost / len(rc):.1f} %" if rc else "-"
        lines.append(f"| `{c}` | {len(rc)} | {n_lost} | {share} | {n_spin} |")
    lost_rows = [r for r in ok if _lost(r)]
    for c in controllers:
        rc = [r for r in ok if r["controller"] == c]
        if any(_lost(r) for r in rc):
            lines += ["", f"What the lost `{c}` runs have in common:", "",
                      "| parameter | lost runs |", "| --- | --- |", *_drivers(spec, rc)]
    lines.append("")

    lines += _fault_section(runs, ok, controllers)

    lines += ["## Results per controller", ""]
    lines.append("Percentiles over the runs that finished, and both ends: the largest value is "
                 "the worst for every metric here, but a lost car can make a metric small.")
    worst_keys: list[tuple[str, str, float, str, str]] = []  # controller, label, value, unit, key
    for c in controllers:
        rc = [r for r in ok if r["controller"] == c]
        n_bad = sum(r["controller"] == c for r in bad)
        lines += ["", f"### `{c}`: {len(rc)} ok, {n_bad} failed or diverged", ""]
        lines += ["| metric | unit | runs | median | p5 | p95 | lowest | lowest run | highest "
                  "| highest run |", "|" + " --- |" * 10]
        for m, label, scale, unit in KEY_METRICS:
            v = _values(rc, m) * scale
            if not v.size:
                lines.append(f"| {label} | {unit} | 0 | - | - | - | - | - | - | - |")
                continue
            hi, lo = _extreme(rc, m, 1.0), _extreme(rc, m, -1.0)
            assert hi is not None and lo is not None  # v is not empty
            p5, p50, p95 = np.percentile(v, [5, 50, 95])
            lines.append(f"| {label} | {unit} | {v.size} | {_fmt(p50)} | {_fmt(p5)} | "
                         f"{_fmt(p95)} | {_fmt(v.min())} | `{lo['key']}` | {_fmt(v.max())} | "
                         f"`{hi['key']}` |")
            worst_keys.append((c, f"highest {label}", float(v.max()), unit, hi["key"]))
            worst_keys.append((c, f"lowest {label}", float(v.min()), unit, lo["key"]))

    lines += ["", "## Plots", ""]
    # the figures are drawn at once, on every core (each is seconds of matplotlib's layout)
    jobs = [partial(_plot_distributions, ok, controllers, out / "distributions.png")]
    names = {p: f"vs_{_safe(p)}.png" for p in spec.parameters}
    for p, pspec in spec.parameters.items():
        order = pspec.values if pspec.kind == "values" else pspec.choice
        jobs.append(partial(_plot_vs, rows, p, controllers, out / names[p], order))
    drawn = run_parallel(jobs)
    if drawn[0]:
        lines += ["![metric distributions per controller](distributions.png)", ""]
    for p, done in zip(spec.parameters, drawn[1:], strict=True):
        if done:
            lines += [f"![metrics vs {p}]({names[p]})", ""]
    if not ok:
        lines += ["No finished run to plot.", ""]

    lines += ["## Worst cases", ""]
    lines.append("Each command re-simulates the run (the resolved configuration is in "
                 "`runs/<key>.toml`) and writes its time series and plots.")
    written: set[str] = set()
    for c, label, value, unit, key in worst_keys:
        run = runs[key]
        if key not in written:
            write_run_config(run, out / "runs" / f"{key}.toml")
            written.add(key)
        lost = " **(control lost)**" if any(r["key"] == key for r in lost_rows) else ""
        lines += ["", f"**`{c}`, {label}: {_fmt(value)} {unit}**{lost} (run `{key}`, "
                  f"{_values_text(run.params)})", "", "```sh",
                  rerun_command(spec, run, out), "```"]

    if lost_rows:
        lines += ["", "## Lost runs", "", "Re-simulate one (up to 10 per controller listed):"]
        for c in controllers:
            for r in [r for r in lost_rows if r["controller"] == c][:10]:
                run = runs[r["key"]]
                if r["key"] not in written:
                    write_run_config(run, out / "runs" / f"{r['key']}.toml")
                    written.add(r["key"])
                why = r["metrics"].get("lost_control_cause")
                t = r["metrics"].get("lost_control_t")
                lines += ["", f"`{c}`, {why} at {_fmt(t)} s ({_values_text(run.params)}):", "",
                          "```sh", rerun_command(spec, run, out), "```"]

    lines += ["", "## Failures", ""]
    if not bad:
        lines.append("None: every stored run finished.")
    else:
        lines += ["| run | controller | status | swept values | error |",
                  "| --- | --- | --- | --- | --- |"]
        for r in bad[:MAX_FAILURES]:
            err = (r["error"] or "").replace("|", "\\|").replace("\n", " ")
            lines.append(f"| `{r['key']}` | {r['controller']} | {r['status']} | "
                         f"{_values_text(r['params'])} | {err} |")
        if len(bad) > MAX_FAILURES:
            lines.append(f"\n... and {len(bad) - MAX_FAILURES} more (in `{STORE_NAME}`).")
        lines += ["", "Re-simulate a failure:"]
        for r in bad[:5]:
            run = runs[r["key"]]
            if r["key"] not in written:
                write_run_config(run, out / "runs" / f"{r['key']}.toml")
                written.add(r["key"])
            lines += ["", "```sh", rerun_command(spec, run, out), "```"]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _fault_section(runs: dict[str, Run], ok: list[dict[str, Any]],
                   controllers: list[str]) -> list[str]:
    """``## Faults``: per fault event (kind, value, channel, onset) and controller, the cars kept
    and lost and the detection time (the median and the largest of ``fault_detect_s``, read
    from the controller's ``fault_code`` diagnostic; empty when the controller has none); then the
    losses per fault kind. Nothing when no run has fault events."""
    faulty = [r for r in ok if runs[r["key"]].faults.events]
    if not faulty:
        return []
    out = ["## Faults", "",
           "Per injected fault (its onset in s) and controller: the runs, the cars kept and lost, "
           "the detection time (from the onset to the controller's first non-zero "
           "`fault_code`, the median and the slowest run; empty: the controller reports no "
           "`fault_code`, or never set it), the "
           "median slip RMS error and the longest time a rear wheel slipped beyond 20 % "
           "(`time_rear_spinning_s`; a car is lost beyond 50 % for 0.2 s).", "",
           "| fault | controller | runs | kept | lost | detected | detection (s) | slowest (s) "
           "| slip RMS error (pp) | rear slip > 20 % (s) |", "|" + " --- |" * 10]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in faulty:
        label = "; ".join(e.label for e in runs[r["key"]].faults.events)
        groups.setdefault((label, r["controller"]), []).append(r)
    for (label, c), rs in sorted(groups.items(), key=lambda kv: (controllers.index(kv[0][1]),
                                                                 kv[0][0])):
        det = [r["metrics"]["fault_detect_s"] for r in rs
               if _is_number(r["metrics"].get("fault_detect_s"))]
        n_lost = sum(_lost(r) for r in rs)
        med = _fmt(float(np.median(det))) if det else ""
        slow = _fmt(float(np.max(det))) if det else ""
        rms = _values(rs, "slip_rms_error") * 100.0
        spin = _values(rs, "time_rear_spinning_s")
        out.append(f"| {label} | `{c}` | {len(rs)} | {len(rs) - n_lost} | {n_lost} | "
                   f"{len(det) if det else ''} | {med} | {slow} | "
                   f"{_fmt(float(np.median(rms))) if rms.size else '-'} | "
                   f"{_fmt(float(spin.max())) if spin.size else '-'} |")
    out += ["", "Cars lost per fault kind (every channel, onset and car of the kind):", "",
            "| kind | channel | controller | runs | lost | rear slip > 20 % (s), longest |",
            "| --- | --- | --- | --- | --- | --- |"]
    kinds: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in faulty:
        ev = runs[r["key"]].faults.events
        kinds.setdefault((", ".join(e.kind for e in ev), ", ".join(e.channel for e in ev),
                          r["controller"]), []).append(r)
    for (kind, ch, c), rs in sorted(kinds.items(), key=lambda kv: (controllers.index(kv[0][2]),
                                                                   kv[0][0], kv[0][1])):
        spin = _values(rs, "time_rear_spinning_s")
        out.append(f"| {kind} | {ch} | `{c}` | {len(rs)} | {sum(_lost(r) for r in rs)} | "
                   f"{_fmt(float(spin.max())) if spin.size else '-'} |")
    return [*out, ""]


def _values_text(params: dict[str, Any]) -> str:
    if not params:
        return "base configuration"
    return ", ".join(f"{k} = {_label(v)}" for k, v in params.items())
