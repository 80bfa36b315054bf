"""Virtual engineers: answer the tuning comparisons automatically from closed-loop metrics.

The paper's engineer judged the tuning manoeuvre on "tracking error, overshoot, disturbance
rejection and damping". An :class:`Oracle` scores a run by a weighted sum of the logarithms of
those metrics (each floored so that a perfect value does not dominate)::

    score = sum_i w_i * log(m_i + floor_i)

and compares two runs by their score difference, which is a weighted log-ratio of their metrics:
it depends on the relative change of each metric, not on its absolute value, so the oracle keeps
working while the plant and its nominal performance change. ``|score_A - score_B| <= tie`` is
"about the same". With a robustness set each manoeuvre's perturbed runs add their mean score,
so a candidate is judged on the perturbed cars as much as on the nominal one. A candidate whose
run diverged or lost the car, on any manoeuvre or in any run
of the session's robustness set (:mod:`wheelslip.tune.robustness`), or whose torque command
oscillates wildly (oscillation index above ``oscillation_limit``), is labelled infeasible and
loses to any feasible run; two infeasible runs are compared by score, or are "about the same"
when neither has one.

The metrics (``wheelslip.sim.metrics`` plus ``oscillation_index``) are:

- ``slip_rms_error``: tracking error of both rear wheels while the controller is active;
- ``overshoot_onset_pp`` and ``overshoot_mu_change_pp``: overshoot at the first activation and
  after the friction changes (disturbance rejection);
- ``settling_time_s``: settling after the onset (a run that never settles counts as the length
  of the active period);
- ``torque_rate_rms_Nmps``: RMS torque-command rate (damping: a ringing or chattering loop has a
  large one);
- ``esc_event_end_error_rms``: the optimal-slip estimator's accuracy, the RMS over the events of
  its error at each event's end (:func:`wheelslip.tune.evaluate.estimator_error`; a slow
  estimate is still far off at the first events' ends). Runs without an estimator have none
  and the term is the same for every candidate.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from wheelslip.errors import TunerError
from wheelslip.tune.defaults import PAPER_VALUES
from wheelslip.tune.evaluate import Evaluation
from wheelslip.tune.pool import Evaluator
from wheelslip.tune.verify import PAIRED_METRICS

#: Metric -> floor added before the logarithm (same units as the metric).
FLOORS = {
    "slip_rms_error": 0.002,  # 0.2 pp
    "overshoot_onset_pp": 0.25,
    "overshoot_mu_change_pp": 0.25,
    "settling_time_s": 0.05,
    "torque_rate_rms_Nmps": 200.0,
    "esc_event_end_error_rms": 0.001,  # 0.1 pp
}


@dataclass(frozen=True)
class Oracle:
    """A scoring rule standing in for the engineer.

    Attributes
    ----------
    name : str
    weights : mapping metric -> weight (>= 0)
    tie : float
        Score difference at or below which two runs are "about the same" (0.02 is a 2 %
        weighted-geometric-mean difference).
    oscillation_limit : float
        Oscillation index (high-frequency torque-command RMS / largest drive torque) above
        which a run is infeasible.
    satisfactory_limit : float
        Oscillation index above which a feasible run is still not satisfactory.
    reference : Evaluation or None
        The configuration the session started from (its sample 0): a candidate that tracks the
        slip, or estimates the optimal slip, worse than it on the runs both made
        (:meth:`keeps`) loses to one that does not, whatever its score. The engineer trades
        smoothness for tracking only above what the team already has. None: scores alone
        (the paper's procedure).
    """

    name: str
    weights: Mapping[str, float]
    tie: float = 0.005
    oscillation_limit: float = 0.15
    satisfactory_limit: float = 0.05
    floors: Mapping[str, float] = field(default_factory=lambda: dict(FLOORS))
    reference: Evaluation | None = field(default=None, compare=False, repr=False)

    def feasible(self, ev: Evaluation) -> bool:
        """Stable and safe: every manoeuvre's run finished with a torque command that does not
        oscillate wildly, and no run (nominal or in the robustness set) lost the car."""
        return ev.safe and all(p.diverged is None and p.metrics.get("oscillation_index", 0.0)
                               <= self.oscillation_limit for p in ev.parts)

    def satisfactory(self, ev: Evaluation) -> bool:
        """Acceptable: feasible and only mildly oscillating on every manoeuvre."""
        return self.feasible(ev) and all(
            p.metrics.get("oscillation_index", 0.0) <= self.satisfactory_limit for p in ev.parts
        )

    def labels(self, ev: Evaluation) -> tuple[bool, bool]:
        """(feasible, satisfactory)."""
        return self.feasible(ev), self.satisfactory(ev)

    def terms(self, ev: Evaluation) -> dict[str, float]:
        """Weighted log terms of the score, summed over the manoeuvres (empty when a run
        diverged). With a robustness set, each manoeuvre's perturbed runs add their mean terms:
        the perturbed cars count as much as the nominal one."""
        if not ev.finished:
            return {}
        out = dict.fromkeys(self.weights, 0.0)
        for part in ev.parts:
            self._add(out, part.metrics, 1.0)
        for sc in dict.fromkeys(r.scenario for r in ev.robust):
            runs = [r for r in ev.robust if r.scenario == sc and r.diverged is None]
            for r in runs:
                self._add(out, r.metrics, 1.0 / len(runs))
        return out

    def _add(self, out: dict[str, float], m: Mapping[str, Any], share: float) -> None:
        for key, w in self.weights.items():
            v = m.get(key)
            if v is None and key == "settling_time_s":
                v = m.get("active_time_s") or 0.0  # never settled: the whole active period
            if v is None:
                v = 0.0  # e.g. no friction change in a shortened run: nothing to penalise
            out[key] += share * w * math.log(max(float(v), 0.0) + self.floors[key])

    def score(self, ev: Evaluation) -> float:
        """Score (lower is better), summed over the manoeuvres; +inf when a run diverged."""
        if not ev.finished:
            return math.inf
        return float(sum(self.terms(ev).values()))

    def keeps(self, ev: Evaluation) -> bool:
        """No worse than :attr:`reference` where the export's verification looks, run for
        run: over the runs both made (each manoeuvre, nominal and perturbed), the median
        log-ratio of each of the verification's figures (:data:`KEPT_METRICS`, floored) is at
        most 0: a large gain in one run does not buy small losses in most. True without a
        reference."""
        ref = self.reference
        if ref is None:
            return True
        own = _runs_by_name(ev)
        theirs = _runs_by_name(ref)
        for value, f in KEPT_METRICS:
            logs = []
            for name, m in own.items():
                a, b = value(m), (value(theirs[name]) if name in theirs else None)
                if a is not None and b is not None:
                    logs.append(math.log((max(float(a), 0.0) + f) / (max(float(b), 0.0) + f)))
            if logs and statistics.median(logs) > 0.0:
                return False
        return True

    def prefer(self, a: Evaluation, b: Evaluation) -> int:
        """-1 when B (the candidate) is better, +1 when A (the best) is better, 0 when about the
        same (the optimiser's code)."""
        fa, fb = self.feasible(a), self.feasible(b)
        if fa != fb:
            return 1 if fa else -1
        ka, kb = self.keeps(a), self.keeps(b)
        if ka != kb:
            return 1 if ka else -1
        sa, sb = self.score(a), self.score(b)
        if math.isinf(sa) and math.isinf(sb):
            return 0
        if abs(sa - sb) <= self.tie:
            return 0
        return -1 if sb < sa else 1

    def pick(self, a: Evaluation, b: Evaluation, c: Evaluation) -> str:
        """The best of three runs, as a person picks it: ``"A"`` (the best so far), ``"B"``,
        ``"C"``, or ``"same"`` when every run is within ``tie`` of the others' scores.

        Feasible runs beat infeasible ones. A (the best so far) is kept when no other run is
        better by more than ``tie``, as :meth:`prefer` keeps it; between B and C the lower
        score wins.
        """
        runs = {"A": a, "B": b, "C": c}
        pool = {k: r for k, r in runs.items() if self.feasible(r)} or runs
        pool = {k: r for k, r in pool.items() if self.keeps(r)} or pool
        scores = {k: self.score(r) for k, r in pool.items()}
        finite = {k: v for k, v in scores.items() if math.isfinite(v)}
        if not finite:
            return "same"
        low = min(finite.values())
        if len(finite) == 3 and max(finite.values()) - low <= self.tie:
            return "same"
        if "A" in finite and finite["A"] <= low + self.tie:
            return "A"
        return min(finite, key=lambda k: (finite[k], k))


#: What :meth:`Oracle.keeps` holds a candidate to: the verification's figures of a run and their
#: floors (:data:`wheelslip.tune.verify.PAIRED_METRICS`: the optimal-slip error and the slip
#: RMS error), so that the session keeps what the export's verification will check.
KEPT_METRICS: tuple[tuple[Callable[[dict[str, Any]], Any], float], ...] = tuple(
    PAIRED_METRICS.values())


def _runs_by_name(ev: Evaluation) -> dict[str, dict[str, Any]]:
    """The metrics of every finished run of ``ev``, by manoeuvre and perturbation."""
    out = {f"nominal {p.scenario}": p.metrics for p in ev.parts if p.diverged is None}
    out.update({f"{r.perturbation} {r.scenario}": r.metrics for r in ev.robust
                if r.diverged is None})
    return out


#: Named oracles. ``engineer``: the paper's criteria with tracking error, damping and the
#: estimator's accuracy weighted most; ``tracker``: tracking error first (a more aggressive
#: taste).
ORACLES: dict[str, Oracle] = {
    "engineer": Oracle("engineer", {
        "slip_rms_error": 0.30, "overshoot_onset_pp": 0.15, "overshoot_mu_change_pp": 0.15,
        "settling_time_s": 0.10, "torque_rate_rms_Nmps": 0.30,
        "esc_event_end_error_rms": 0.30,
    }),
    "tracker": Oracle("tracker", {
        "slip_rms_error": 0.60, "overshoot_onset_pp": 0.10, "overshoot_mu_change_pp": 0.10,
        "settling_time_s": 0.10, "torque_rate_rms_Nmps": 0.10,
        "esc_event_end_error_rms": 0.10,
    }),
}


def get_oracle(name: str) -> Oracle:
    """The oracle called ``name`` (see :data:`ORACLES`)."""
    try:
        return ORACLES[name]
    except KeyError:
        raise TunerError(
            f"oracle: expected one of {', '.join(ORACLES)}, received {name!r}"
        ) from None


def run_oracle(session, oracle: Oracle | str, evaluator: Evaluator | None = None,
               progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Answer every remaining comparison of ``session`` with ``oracle``; returns a summary.

    Each answer is committed before the next candidate is computed, so an interrupted run
    resumes where it stopped (and gives the same result). Scores are stored with the metrics.
    """
    oracle = get_oracle(oracle) if isinstance(oracle, str) else oracle
    own = evaluator is None
    ev = Evaluator(session.spec.eval_spec, workers=0) if evaluator is None else evaluator
    t0 = time.perf_counter()
    try:
        if session.spec.start is not None and oracle.reference is None:
            oracle = replace(oracle, reference=ev.result(session.spec.start))
        while (comp := session.current()) is not None:
            runs = [ev.result(x) for x in comp.xs]
            a, b = runs[0], runs[1]
            three = {}
            if comp.c is None:
                pref: int | str = oracle.prefer(a, b)
            else:  # the best of three
                pref = oracle.pick(a, b, runs[2])
                three = dict(c_labels=oracle.labels(runs[2]))
            metrics = tuple({**r.stored_metrics(), "score": _finite(oracle.score(r))}
                            for r in runs)
            session.answer(pref, oracle.labels(b), oracle.labels(a) if comp.a_labels is None
                           else None, source=f"oracle:{oracle.name}", metrics=metrics, **three)
            if progress is not None:
                progress(comp.k, session.spec.iterations)
        best = session.best
        best_ev = ev.result(best)
    finally:
        if own:
            ev.close()
    return {
        "oracle": oracle.name,
        "iterations": session.spec.iterations,
        "seed": session.spec.seed,
        "best": dict(zip(session.spec.names, best.tolist(), strict=True)),
        "best_sample": session.optimizer.best_index,
        "metrics": best_ev.metrics,
        "score": _finite(oracle.score(best_ev)),
        "seconds": time.perf_counter() - t0,
    }


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None


#: Metrics reported for the found and the paper's parameters.
REPORT_METRICS = ("slip_rms_error", "overshoot_onset_pp", "overshoot_mu_change_pp",
                  "settling_time_s", "torque_rate_rms_Nmps", "oscillation_index",
                  "esc_event_end_error_rms")


def reference_point(spec) -> tuple[float, ...]:
    """What the session's best is compared with: the paper's value of P, Q, N and the
    configuration's (hand-set) value of any other tuned parameter."""
    from wheelslip.setup.config import load_config
    from wheelslip.tune.defaults import PARAMETERS
    from wheelslip.tune.params import config_value

    cfg = load_config(spec.config_path)
    paper = dict(zip(PARAMETERS, PAPER_VALUES, strict=True))
    return tuple(paper[n] if n in paper else config_value(cfg, n) for n in spec.names)


def compare_with_paper(session, oracle: Oracle | str, evaluator: Evaluator) -> dict[str, Any]:
    """The session's current best next to the reference (:func:`reference_point`: the paper's
    250, 250, 1450 for P, Q, N), on the session's scenario: parameters, metrics, oracle scores,
    feasibility and the oracle's preference."""
    o = get_oracle(oracle) if isinstance(oracle, str) else oracle
    ref = reference_point(session.spec)
    paper = evaluator.result(ref)
    found = evaluator.result(session.best)
    names = tuple(session.spec.names)
    pref = o.prefer(paper, found)
    rows = [{"metric": k, "found": found.metrics.get(k), "paper": paper.metrics.get(k)}
            for k in REPORT_METRICS]
    return {
        "oracle": o.name,
        "iterations": session.spec.iterations,
        "answered": session.n_answered,
        "seed": session.spec.seed,
        "scenario": session.spec.scenario,
        "found": dict(zip(names, found.x, strict=True)),
        "paper": dict(zip(names, ref, strict=True)),
        "metrics": {"found": found.metrics, "paper": paper.metrics},
        "score": {"found": _finite(o.score(found)), "paper": _finite(o.score(paper))},
        "feasible": {"found": o.feasible(found), "paper": o.feasible(paper)},
        "diverged": {"found": found.diverged, "paper": paper.diverged},
        "preference": {-1: "found", 1: "paper", 0: "same"}[pref],
        "rows": rows,
    }


def paper_vs_oracle(session_path: str | Path | None = None, *, oracle: str = "engineer",
                    iterations: int = 50, seed: int = 0, n_initial: int = 13,
                    scenario: str | None = None, config_path: str | None = None,
                    progress: Callable[[int, int], None] | None = None,
                    params: Sequence[str] | None = None,
                    controller: str | None = None,
                    robustness: Sequence[Any] | None = None,
                    backend: str | None = None) -> dict[str, Any]:
    """Run (or resume) the oracle's tuning and compare its result with the paper's P, Q, N.

    Parameters
    ----------
    session_path : path, optional
        Session file; a temporary one when None. A complete session is only read (its options
        must match the arguments).
    oracle, iterations, seed, n_initial, scenario, config_path
        As for ``wheelslip tune --oracle``.
    params : sequence of str, optional
        ``--param`` items (default the MPC's P, Q, N).
    controller : str, optional
        Controller stack tuned (default ``mpc-esc``).
    robustness : sequence of Perturbation, optional
        The session's robustness set (:mod:`wheelslip.tune.robustness`; default none).
    backend : str, optional
        Simulation backend of the runs (default: the compiled loop where it can run).

    Returns
    -------
    dict
        ``found`` and ``paper`` (P, Q, N), ``metrics`` ``{"found": ..., "paper": ...}`` on the
        tuning manoeuvre, their oracle ``score`` and ``feasible`` flags, the oracle's
        ``preference`` between them (``"found"``, ``"paper"`` or ``"same"``), ``rows``
        (metric, found, paper) ready for a table, and ``seconds`` of the tuning.
    """
    import tempfile

    from wheelslip.tune.defaults import DEFAULT_SCENARIO
    from wheelslip.tune.session import TuningSession

    o = get_oracle(oracle)
    given: dict[str, Any] = dict(iterations=iterations, seed=seed, n_initial=n_initial,
                 scenario=scenario or DEFAULT_SCENARIO, interface=f"oracle:{o.name}")
    if config_path is not None:
        given["config_path"] = str(config_path)
    if params:
        from wheelslip.tune.params import check_with_config, parse_params

        ps = parse_params(params)
        check_with_config(ps, given.get("config_path"), controller, [given["scenario"]])
        given.update(names=ps.names, lower=ps.lower, upper=ps.upper, integer=ps.integer,
                     log=ps.log)
    if controller is not None:
        given["controller"] = controller
    if robustness is not None:
        given["robustness"] = tuple(robustness)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(session_path) if session_path is not None else Path(tmp) / "oracle.sqlite"
        with TuningSession.open(path, **given) as s, \
                Evaluator(replace(s.spec.eval_spec, backend=backend)) as ev:
            run = run_oracle(s, o, ev, progress)
            out = compare_with_paper(s, o, ev)
    out["seconds"] = run["seconds"]
    return out


#: Column headings for people: both columns are our simulation, with two sets of P, Q, N.
FOUND_COLUMN = "found P, Q, N"
PAPER_COLUMN = "paper's P, Q, N"


def display_rows(result: Mapping[str, Any]) -> list[tuple[str, Any, Any]]:
    """``(label with unit, found, paper)`` of :func:`compare_with_paper`'s metric rows in the
    units a person reads (slip in pp, not fractions), then the oracle score."""
    from wheelslip.tune.defaults import KEY_METRICS

    units = {k: (label, scale, unit) for k, label, scale, unit in KEY_METRICS}
    out = []
    for r in result["rows"]:
        label, scale, unit = units.get(r["metric"], (r["metric"], 1.0, "-"))
        f, p = (None if v is None else v * scale for v in (r["found"], r["paper"]))
        out.append((f"{label} ({unit})", f, p))
    s = result["score"]
    out.append(("oracle score (-, lower is better)", s["found"], s["paper"]))
    return out


def format_comparison(result: Mapping[str, Any]) -> str:
    """Plain-text table of :func:`paper_vs_oracle`'s result; both columns are our simulation of
    the tuning manoeuvre, with the found and with the paper's P, Q, N."""
    f, p = result["found"], result["paper"]
    pqn = list(f) == ["P", "Q", "N"]
    heads = (FOUND_COLUMN, PAPER_COLUMN) if pqn else ("found", "paper / config")
    lines = [
        f"oracle {result['oracle']!r}, {result['iterations']} comparisons, seed {result['seed']}, "
        f"scenario {result['scenario']} (both columns simulated here)",
        f"{'':34s} {heads[0]:>15s} {heads[1]:>15s}",
        f"{', '.join(short(n) for n in f):34s} {_values(f):>15s} {_values(p):>15s}"
        if len(f) <= 3 else "\n".join(f"{short(n):34s} {f[n]:>15.4g} {p[n]:>15.4g}" for n in f),
    ]
    for label, fv, pv in display_rows(result):
        lines.append(f"{label:34s} {_fmt(fv):>15s} {_fmt(pv):>15s}")
    lines.append(f"oracle prefers: {result['preference']} {', '.join(short(n) for n in f)}")
    return "\n".join(lines)


def _values(d: Mapping[str, float]) -> str:
    return ", ".join(f"{v:.4g}" for v in d.values())


def short(name: str) -> str:
    """Last component of a parameter path (``controller.esc.gain`` -> ``gain``)."""
    return name.rsplit(".", 1)[-1]


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    return f"{v:.4g}"
