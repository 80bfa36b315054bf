"""Verification of a tuned configuration before it is exported (``wheelslip tune-export``).

The tuned configuration (the session's best on its ``--config``) and the defaults (the same
``--config`` without the tuned values) run the same robustness sweep: the same perturbed cars,
roads and sensor noise, run for run, so that only the tuned values differ. The verdict counts
the cars lost on each side and compares, run for run, the optimal-slip estimate's error
(:func:`optimal_slip_error`) and the slip tracking error. A tuned configuration that loses a
car, whose median over the runs of the per-run ratio tuned / defaults (each figure floored, as
the oracle floors it) exceeds 1 + :data:`TOLERANCE`, or that is worse run for run at
:data:`PAIRED_P`, is refused.

The ratio is taken run for run because the runs are not alike: a sweep mixes manoeuvres and
roads whose figures differ by a factor of ten and more, and the median of such a pool sits
wherever the groups meet. Compared side against side, the light car's tuned configuration had
the better median slip RMS in each of the two sweeps (0.685 against 0.777 pp, 0.443 against
0.474 pp) and the worse pooled one (0.625 against 0.597 pp); the sides' medians are still
reported.

The built-in sweep (:func:`builtin_sweeps`) is compact, 48 runs a side: the tuning manoeuvre
with four friction profiles (the paper's drop, a deeper one, split friction, grip halved in the
corner) x 6 cars, and the 100 s ESC cycles on grip 0.4, 0.6, 0.9 x 8 cars; the cars are drawn
around the configured one (slip stiffness ``LKX`` and peak friction ``LMUX`` scaled, mass
+-8 %, up to 20 ms of wheel-speed delay, inverter lag up to 25-30 ms, sensor noise, downforce).
``--verify-sweep FILE`` runs a sweep file's scenario and parameters instead (its ``config`` and
``controllers`` replaced by the two configurations and the session's controller).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager, nullcontext
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wheelslip.errors import TunerError

#: The median per-run ratio tuned / defaults may exceed 1 by this share and still count as no
#: worse: the ratio's own noise. Over the 48 runs of the built-in sweep its bootstrap standard
#: deviation was 0.011-0.064 for the optimal-slip error (median 0.047, 20 tuned configurations of
#: five cars) and 0.001-0.011 for the slip RMS, whose small consistent losses the paired test
#: (:data:`PAIRED_P`) refuses.
TOLERANCE = 0.05
#: A tuned configuration worse than the defaults run for run at this one-sided significance
#: (Wilcoxon signed-rank test over the paired runs) is refused, within the tolerance too: the two
#: sides share cars, roads and noise, so a loss in most runs is no noise (a GT tuning on two
#: manoeuvres: slip RMS higher in 43 of 48 runs, p < 0.001, its median 2.1 % above).
PAIRED_P = 0.01
#: Seed of the built-in sweep's draws and noise.
SEED = 24
#: Where the runs are stored inside the export directory (a second export resumes them).
VERIFY_DIR = "verification"

Progress = Callable[[int, int, int], None]


def optimal_slip_error(metrics: dict[str, Any]) -> float | None:
    """A run's optimal-slip estimate error (fraction): the largest event-end error from the
    5th event on (``esc_event_end_error_max``, the sweep report's figure), or for a manoeuvre
    with fewer events the last event's (``|esc_error_final|``); None without an estimator."""
    v = metrics.get("esc_event_end_error_max")
    if v is None:
        v = metrics.get("esc_error_final")
    return None if v is None else abs(float(v))


def builtin_sweeps(config_path: str | None) -> list[dict[str, Any]]:
    """The built-in verification sweep around the car of ``config_path`` (the package's
    default car when None), as sweep-file data without ``config`` and ``controllers``."""
    from wheelslip.setup.config import load_config
    from wheelslip.tune.robustness import nominal_value

    cfg = load_config(config_path)
    lkx, lmux = nominal_value(cfg, "tire.LKX"), nominal_value(cfg, "tire.LMUX")
    mass = cfg.vehicle.body.mass
    lag = cfg.vehicle.motor.time_constant
    area = cfg.vehicle.aero.downforce_area

    def around(v: float, lo: float, hi: float) -> dict[str, list[float]]:
        return {"uniform": [round(v * lo, 6), round(v * hi, 6)]}

    car = {
        "tire.LMUX": around(lmux, 0.9, 1.1),
        "vehicle.body.mass": around(mass, 0.92, 1.08),
        "vehicle.sensors.wheel_speed_noise": {"loguniform": [0.005, 0.05]},
        "vehicle.sensors.wheel_speed_delay": {"choice": [0.0, 0.01, 0.02]},
    }
    return [
        {"sweep": {"name": "verify-tuning-manoeuvre", "scenario": "paper-tuning-manoeuvre",
                   "seed": SEED, "samples": 6},
         "parameters": {
             "road.time_steps": {"values": [
                 [[5.0, 0.4, 0.4], [7.0, 0.6, 0.6]],      # the paper's drop
                 [[5.0, 0.2, 0.2], [7.0, 0.6, 0.6]],      # a deeper drop
                 [[5.0, 0.3, 0.6], [7.0, 0.6, 0.6]],      # split friction
                 [[8.5, 0.3, 0.3], [10.5, 0.6, 0.6]],     # grip halved in the corner
             ]},
             "tire.LKX": around(lkx, 0.7, 1.4),
             "vehicle.motor.time_constant": {"uniform": [lag, max(0.025, 2 * lag)]},
             **car,
         }},
        {"sweep": {"name": "verify-esc-cycles", "scenario": "paper-esc-cycles", "seed": SEED,
                   "samples": 8},
         "parameters": {
             "road.mu": {"values": [0.4, 0.6, 0.9]},
             "tire.LKX": around(lkx, 0.6, 1.6),
             "vehicle.motor.time_constant": {"uniform": [lag, max(0.03, 2 * lag)]},
             "vehicle.aero.downforce_area": around(area, 0.8, 2.0),
             **car,
         }},
    ]


def sweep_file_data(path: str | Path) -> dict[str, Any]:
    """A sweep file's data for :func:`verify` (``config`` and ``controllers`` are replaced)."""
    from wheelslip.config import read_toml
    from wheelslip.errors import ConfigError

    try:
        data = read_toml(path)
    except ConfigError as err:
        raise TunerError(f"--verify-sweep: {err}") from None
    if not isinstance(data.get("sweep"), dict):
        raise TunerError(f"--verify-sweep {path}: expected a sweep file with a [sweep] table")
    data["_base_dir"] = str(Path(path).resolve().parent)
    data["_source"] = str(path)
    return data


@dataclass
class Side:
    """The figures of one configuration over the verification runs (fractions)."""

    runs: int = 0
    lost: int = 0
    failed: int = 0
    optimal_slip_error: float | None = None
    slip_rms_error: float | None = None
    lost_runs: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)


@dataclass
class Paired:
    """One metric run for run: the runs both sides finished with it, in how many the tuned
    one is worse, the median over them of the ratio tuned / defaults (each value plus the
    metric's floor; None without runs) and the one-sided p-value of "the tuned one is worse"
    (None: under 6 runs that differ)."""

    runs: int = 0
    worse: int = 0
    median_ratio: float | None = None
    p: float | None = None


#: The figures compared run for run: label -> (a run's value from its metrics, the floor added
#: to it before a ratio: the oracle's floor for the same figure, 0.1 and 0.2 pp).
PAIRED_METRICS: dict[str, tuple[Callable[[dict[str, Any]], float | None], float]] = {
    "optimal-slip error": (optimal_slip_error, 0.001),
    "slip RMS error": (lambda m: m.get("slip_rms_error"), 0.002),
}


def paired(tuned_rows: Sequence[dict[str, Any]], default_rows: Sequence[dict[str, Any]]
           ) -> dict[str, Paired]:
    """:data:`PAIRED_METRICS` of the same runs on both sides (rows in the same order)."""
    from scipy.stats import wilcoxon  # here: scipy.stats costs ~0.5 s of import

    out = {}
    for label, (value, floor) in PAIRED_METRICS.items():
        pairs = []
        for t, d in zip(tuned_rows, default_rows, strict=True):
            if t["status"] == "ok" and d["status"] == "ok":
                a, b = value(t["metrics"] or {}), value(d["metrics"] or {})
                if a is not None and b is not None and math.isfinite(a) and math.isfinite(b):
                    pairs.append((float(a), float(b)))
        diffs = [a - b for a, b in pairs]
        pr = Paired(runs=len(diffs), worse=sum(x > 0.0 for x in diffs))
        if pairs:
            pr.median_ratio = float(np.median([(max(a, 0.0) + floor) / (max(b, 0.0) + floor)
                                               for a, b in pairs]))
        if sum(x != 0.0 for x in diffs) >= 6:
            pr.p = float(wilcoxon(diffs, alternative="greater").pvalue)
        out[label] = pr
    return out


@dataclass
class Verdict:
    """Tuned against defaults over the verification sweep, and why the tuned one is refused
    (an empty ``refused``: it passes)."""

    sweeps: list[str]
    tuned: Side
    defaults: Side
    refused: list[str] = field(default_factory=list)
    per_sweep: dict[str, dict[str, Side]] = field(default_factory=dict)
    paired: dict[str, Paired] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return not self.refused

    def to_dict(self) -> dict[str, Any]:
        return {"passed": self.passed, "refused": self.refused, "sweeps": self.sweeps,
                "tolerance": TOLERANCE, "tuned": asdict(self.tuned),
                "defaults": asdict(self.defaults),
                "per_sweep": {sc: {k: asdict(v) for k, v in d.items()}
                              for sc, d in self.per_sweep.items()},
                "paired": {k: asdict(v) for k, v in self.paired.items()}, "paired_p": PAIRED_P}

    def lines(self) -> list[str]:
        """The verdict as text lines (best.toml's header, the command's output)."""
        t, d = self.tuned, self.defaults
        out = [
            f"verification: {t.runs} runs a side ({', '.join(self.sweeps)}), the tuned "
            f"configuration against the defaults, same cars, roads and noise",
            f"  cars lost: tuned {t.lost} of {t.runs}, defaults {d.lost} of {d.runs}",
            f"  median optimal-slip error: tuned {_pp(t.optimal_slip_error)}, defaults "
            f"{_pp(d.optimal_slip_error)}",
            f"  median slip RMS error: tuned {_pp(t.slip_rms_error)}, defaults "
            f"{_pp(d.slip_rms_error)}",
        ]
        if self.paired:
            out.append("  run for run, the tuned one worse: " + ", ".join(
                f"{label} in {pr.worse} of {pr.runs}" for label, pr in self.paired.items()))
            out.append("  median ratio tuned / defaults: " + ", ".join(
                f"{label} {_ratio(pr.median_ratio)}" for label, pr in self.paired.items()))
        out.append("  verdict: passed" if self.passed
                   else "  verdict: REFUSED: " + "; ".join(self.refused))
        return out


def _pp(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.3f} pp"


def _ratio(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


def _median(values: Sequence[float | None]) -> float | None:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.median(vals)) if vals else None


def _side(rows: list[dict[str, Any]]) -> Side:
    s = Side(runs=len(rows))
    for r in rows:
        m = r["metrics"] or {}
        where = f"{r['scenario']} {json.dumps(r['params'], sort_keys=True)}"
        if r["status"] == "failed":
            s.failed += 1
            s.errors.append(f"{where}: {r['error']}")
        elif r["status"] == "diverged" or m.get("lost_control"):
            s.lost += 1
            s.lost_runs.append(where)
    ok = [r["metrics"] for r in rows if r["status"] == "ok"]
    s.optimal_slip_error = _median([optimal_slip_error(m) for m in ok])
    s.slip_rms_error = _median([m.get("slip_rms_error") for m in ok])
    return s


def judge(tuned: Side, defaults: Side, run_for_run: dict[str, Paired] | None = None,
          tolerance: float = TOLERANCE) -> list[str]:
    """Why ``tuned`` is refused: a car lost, a failed run, or a figure of ``run_for_run`` worse
    than the defaults': its median ratio above 1 + ``tolerance``, or worse run for run at
    :data:`PAIRED_P`."""
    out = []
    if tuned.failed or defaults.failed:
        first = (tuned.errors or defaults.errors)[0]
        out.append(f"{tuned.failed + defaults.failed} runs failed ({first})")
    if tuned.lost:
        out.append(f"loses {tuned.lost} of {tuned.runs} cars (defaults {defaults.lost})")
    for label, pr in (run_for_run or {}).items():
        if pr.median_ratio is not None and pr.median_ratio > 1.0 + tolerance:
            out.append(f"{label} {pr.median_ratio:.3f} times the defaults' (the median over "
                       f"{pr.runs} runs)")
        if pr.p is not None and pr.p < PAIRED_P:
            out.append(f"{label} worse run for run in {pr.worse} of {pr.runs} runs "
                       f"(Wilcoxon p {pr.p:.2g})")
    return out


def _specs(data: dict[str, Any], config: str | None, controller: str):
    from wheelslip.sweep.spec import parse_sweep

    d = {k: v for k, v in data.items() if not k.startswith("_")}
    sweep = {**d["sweep"], "controllers": [controller]}
    sweep.pop("config", None)
    if config is not None:
        sweep["config"] = str(Path(config).resolve())
    source = data.get("_source", f"<{sweep.get('name', 'verify')}>")
    return parse_sweep({**d, "sweep": sweep}, source=source,
                       base_dir=data.get("_base_dir", "."))


def paired_runs(defaults_spec, tuned_spec):
    """The runs of ``defaults_spec`` and the same runs (parameter point, noise seed, faults)
    with ``tuned_spec``'s configuration."""
    from wheelslip.sweep.runs import Run, plan_runs, resolve, run_key

    base = plan_runs(defaults_spec)
    tuned = []
    for r in base:
        cfg, faults = resolve(tuned_spec, r.params)
        cfg = cfg.model_copy(update={"simulation": cfg.simulation.model_copy(
            update={"seed": r.seed})})
        key = run_key(cfg, r.scenario, r.controller, r.seed, r.duration, faults)
        tuned.append(Run(key, r.scenario, r.controller, r.seed, r.duration, cfg, faults,
                         dict(r.params), r.repeat))
    return base, tuned


def verify(tuned_config: str | Path, defaults_config: str | None, out_dir: str | Path, *,
           controller: str = "mpc-esc", sweeps: Sequence[dict[str, Any]] | None = None,
           workers: int | None = None,
           progress: Callable[[str], AbstractContextManager[Progress]] | None = None,
           tolerance: float = TOLERANCE) -> Verdict:
    """Run the verification sweep of ``tuned_config`` against ``defaults_config`` (TOML files;
    None: the package defaults) and judge it.

    Parameters
    ----------
    sweeps : sweep-file data (:func:`builtin_sweeps`, :func:`sweep_file_data`); default the
        built-in sweep around the defaults' car.
    out_dir : the runs are stored in ``out_dir/verification/`` (a second call resumes them).
    workers : local worker processes (default: all cores).
    progress : a factory of ``(done, total, failures)`` callbacks by label (a context manager,
        e.g. :func:`wheelslip.sweep.progress.sweep_progress`).
    """
    from wheelslip.sweep.execute import execute, open_executor
    from wheelslip.sweep.store import RunStore

    data = list(sweeps) if sweeps is not None else builtin_sweeps(defaults_config)
    store_dir = Path(out_dir) / VERIFY_DIR
    pairs = []
    for d in data:
        ds = _specs(d, defaults_config, controller)
        ts = _specs(d, str(tuned_config), controller)
        pairs.append((ds.name, ds.sweep.scenario, *paired_runs(ds, ts)))
    total = sum(len(b) + len(t) for _, _, b, t in pairs)
    stores = {side: RunStore(store_dir / f"{side}.sqlite") for side in ("defaults", "tuned")}
    try:
        todo: dict[str, list[Any]] = {side: [] for side in stores}
        for _, _, base, tuned in pairs:
            todo["defaults"] += base
            todo["tuned"] += tuned
        have = {side: stores[side].keys() for side in stores}
        missing = {side: [r for r in todo[side] if r.key not in have[side]] for side in stores}
        done = total - sum(len(v) for v in missing.values())
        ctx = progress("verification") if progress is not None else nullcontext(None)
        with ctx as cb:
            if any(missing.values()):
                with open_executor(workers) as (ex, n):
                    for side in ("defaults", "tuned"):
                        executed, _ = execute(missing[side], ex, n, stores[side], cb, done,
                                              total)
                        done += executed
            elif cb is not None:
                cb(total, total, 0)
        rows = {side: {r["key"]: r for r in stores[side].rows()} for side in stores}
    finally:
        for st in stores.values():
            st.close()
    names, per = [], {}
    all_rows: dict[str, list[dict[str, Any]]] = {"defaults": [], "tuned": []}
    for name, scenario, base, tuned in pairs:
        names.append(f"{name}: {scenario} x {len(base)}")
        sel = {"defaults": [rows["defaults"][r.key] for r in base],
               "tuned": [rows["tuned"][r.key] for r in tuned]}
        per[name] = {k: _side(v) for k, v in sel.items()}
        for k in all_rows:
            all_rows[k] += sel[k]
    tuned_side, defaults_side = _side(all_rows["tuned"]), _side(all_rows["defaults"])
    pairs_of = paired(all_rows["tuned"], all_rows["defaults"])
    return Verdict(names, tuned_side, defaults_side,
                   judge(tuned_side, defaults_side, pairs_of, tolerance), per, pairs_of)
