"""Benchmark problems of the C-GLISp paper and a synthetic comparator to run them.

Problems (definitions and bounds as in Zhu, Piga & Bemporad 2022 and the public ``glis``
examples):

``mishra_bird``
    Mishra's bird function on [-10, -2] x [-6.5, 0] with the unknown constraint
    ``(x1 + 9)^2 + (x2 + 3)^2 <= 9``; constrained optimum -48.406 at (-9.3669, -1.6278).
    (The textbook constraint ``(x1 + 5)^2 + (x2 + 5)^2 < 25`` contains the unconstrained optimum
    -106.76 and is not the C-GLISp benchmark.)
``camel_six_humps``
    Six-hump camel on [-2, 2] x [-1, 1], feasible when ``x1^2 + (x2 + 0.04)^2 <= 0.8`` and
    satisfactory inside a five-sided polygon; optimum over feasible and satisfactory points
    -0.905 at (0.0781, 0.6562).

The comparator plays the person: a sample that is feasible and satisfactory beats one that is
not; two such samples are ranked by the objective (tolerance 1e-4); two samples that are not
are ranked by their total constraint violation (``infeasible="violation"``, default) or by the
objective (``infeasible="objective"``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from wheelslip.errors import TunerError
from wheelslip.tune.cglisp import CGLISp
from wheelslip.tune.labels import pick_rows

COMPARE_TOL = 1e-4  #: objective difference under which the comparator answers 0
SUCCESS_REL = 0.05  #: a run succeeds when its final best is within 5 % of the optimum


@dataclass(frozen=True)
class Problem:
    """A constrained benchmark: minimise ``f`` subject to ``g(x) <= 0`` and ``s(x) <= 0``."""

    name: str
    lower: np.ndarray
    upper: np.ndarray
    f: Callable[[np.ndarray], float]
    g: Callable[[np.ndarray], float] | None  # unknown (feasibility) constraint violation
    s: Callable[[np.ndarray], float] | None  # satisfaction violation
    f_opt: float
    x_opt: np.ndarray

    def feasible(self, x: np.ndarray) -> bool:
        return self.g is None or self.g(x) < 1e-6

    def satisfactory(self, x: np.ndarray) -> bool:
        return self.s is None or self.s(x) < 1e-6

    def violation(self, x: np.ndarray) -> float:
        """Total violation ``max(g, 0) + max(s, 0)`` (0 for good points)."""
        v = 0.0
        if self.g is not None:
            v += max(self.g(x), 0.0)
        if self.s is not None:
            v += max(self.s(x), 0.0)
        return v

    def success(self, x: np.ndarray) -> bool:
        """Feasible, satisfactory and within 5 % of the optimum."""
        return (
            self.feasible(x)
            and self.satisfactory(x)
            and self.f(x) <= self.f_opt + SUCCESS_REL * abs(self.f_opt)
        )


def _mishra_bird(x: np.ndarray) -> float:
    a, b = x[0], x[1]
    return float(
        np.sin(b) * np.exp((1.0 - np.cos(a)) ** 2)
        + np.cos(a) * np.exp((1.0 - np.sin(b)) ** 2)
        + (a - b) ** 2
    )


def _camel(x: np.ndarray) -> float:
    a, b = x[0], x[1]
    return float((4.0 - 2.1 * a**2 + a**4 / 3.0) * a**2 + a * b + (4.0 * b**2 - 4.0) * b**2)


_CAMEL_SAT_A = np.array([[1.6295, 1.0], [0.5, 3.875], [-4.3023, -4.0], [-2.0, 1.0], [0.5, -1.0]])
_CAMEL_SAT_B = np.array([3.0786, 3.324, -1.4909, 0.5, 0.5])


PROBLEMS: dict[str, Problem] = {
    "mishra_bird": Problem(
        name="mishra_bird",
        lower=np.array([-10.0, -6.5]),
        upper=np.array([-2.0, 0.0]),
        f=_mishra_bird,
        g=lambda x: float((x[0] + 9.0) ** 2 + (x[1] + 3.0) ** 2 - 9.0),
        s=None,
        f_opt=-48.4060,
        x_opt=np.array([-9.3669, -1.62779]),
    ),
    "camel_six_humps": Problem(
        name="camel_six_humps",
        lower=np.array([-2.0, -1.0]),
        upper=np.array([2.0, 1.0]),
        f=_camel,
        g=lambda x: float(x[0] ** 2 + (x[1] + 0.04) ** 2 - 0.8),
        s=lambda x: float(np.sum(np.maximum(_CAMEL_SAT_A @ x - _CAMEL_SAT_B, 0.0))),
        f_opt=-0.9050,
        x_opt=np.array([0.0781, 0.6562]),
    ),
}


def get_problem(name: str) -> Problem:
    """Benchmark problem by name (see :data:`PROBLEMS`)."""
    try:
        return PROBLEMS[name]
    except KeyError:
        raise TunerError(
            f"problem: expected one of {sorted(PROBLEMS)}, received {name!r}"
        ) from None


def compare(
    problem: Problem, x: np.ndarray, best: np.ndarray, infeasible: str = "violation"
) -> int:
    """Synthetic preference of ``x`` against ``best``: -1 ``x`` better, 0 same, +1 worse."""
    gx = problem.feasible(x) and problem.satisfactory(x)
    gb = problem.feasible(best) and problem.satisfactory(best)
    if gx != gb:
        return -1 if gx else 1
    if not gx and infeasible == "violation":
        vx, vb = problem.violation(x), problem.violation(best)
    else:
        vx, vb = problem.f(x), problem.f(best)
    if vx < vb - COMPARE_TOL:
        return -1
    if vx > vb + COMPARE_TOL:
        return 1
    return 0


def run_problem(
    problem: str | Problem,
    seed: int = 0,
    *,
    max_evals: int = 50,
    n_initial: int = 13,
    infeasible: str = "violation",
    **options,
) -> CGLISp:
    """One C-GLISp run on a benchmark with the synthetic comparator; returns the optimiser.

    With ``candidates=3`` (in ``options``) each question's two samples are judged together, the
    best of three (:func:`pick_of_three`), as a person answers a three-run question."""
    p = get_problem(problem) if isinstance(problem, str) else problem
    if infeasible not in ("violation", "objective"):
        raise TunerError(
            f"infeasible: expected 'violation' or 'objective', received {infeasible!r}"
        )
    opt = CGLISp(p.lower, p.upper, n_initial=n_initial, max_evals=max_evals, seed=seed, **options)
    while not opt.done:
        xs, best = opt.ask_question()
        if best is None or len(xs) == 1:  # sample 0, or a budget ending inside a question
            pref = None if best is None else compare(p, xs[0], best, infeasible)
            opt.tell(pref, feasible=p.feasible(xs[0]), satisfactory=p.satisfactory(xs[0]))
            continue
        (pb, nb), (pc, _) = pick_rows(pick_of_three(p, best, xs[0], xs[1], infeasible))
        opt.tell(pb, feasible=p.feasible(xs[0]), satisfactory=p.satisfactory(xs[0]),
                 against_next=nb)
        opt.tell(pc, feasible=p.feasible(xs[1]), satisfactory=p.satisfactory(xs[1]))
    return opt


def pick_of_three(problem: Problem, a: np.ndarray, b: np.ndarray, c: np.ndarray,
                  infeasible: str = "violation") -> int | None:
    """Synthetic best of three (``candidates=3``) by :func:`compare`: 0 ``a`` (the best so
    far, kept unless another is strictly better), 1 ``b``, 2 ``c``; None when all three
    compare equal."""
    pick, cur = 0, a
    for i, x in ((1, b), (2, c)):
        if compare(problem, x, cur, infeasible) == -1:
            pick, cur = i, x
    if pick == 0 and compare(problem, b, a, infeasible) == 0 and compare(
            problem, c, a, infeasible) == 0:
        return None
    return pick


def run_benchmark(
    problem: str,
    seeds: Iterable[int] = range(10),
    max_evals: int = 50,
    n_initial: int = 13,
    *,
    infeasible: str = "violation",
    **options,
) -> dict:
    """Run C-GLISp on a benchmark for several seeds; judged on the final best point.

    Returns
    -------
    dict
        ``problem``, ``f_opt``, ``max_evals``, ``n_initial``, ``infeasible``, ``runs`` (one dict
        per seed: ``seed``, ``x_best``, ``f_best``, ``feasible`` (and satisfactory),
        ``success``, ``s_per_iter_mean``, ``s_per_iter_max``), ``successes``, ``n_runs``,
        ``median_f_best``, ``s_per_iter_mean``, ``s_per_iter_max``, ``wall_s``.
    """
    p = get_problem(problem)
    runs = []
    t0 = time.perf_counter()
    for seed in seeds:
        opt = run_problem(
            p, seed, max_evals=max_evals, n_initial=n_initial, infeasible=infeasible, **options
        )
        xb = opt.best
        if xb is None:
            raise TunerError(f"{p.name}, seed {seed}: the run answered no sample")
        it = opt.iteration_seconds()
        runs.append(
            {
                "seed": int(seed),
                "x_best": xb.tolist(),
                "f_best": p.f(xb),
                "feasible": bool(p.feasible(xb) and p.satisfactory(xb)),
                "success": bool(p.success(xb)),
                "s_per_iter_mean": float(it.mean()) if it.size else 0.0,
                "s_per_iter_max": float(it.max()) if it.size else 0.0,
            }
        )
    return {
        "problem": p.name,
        "f_opt": p.f_opt,
        "max_evals": max_evals,
        "n_initial": n_initial,
        "infeasible": infeasible,
        "runs": runs,
        "successes": sum(r["success"] for r in runs),
        "n_runs": len(runs),
        "median_f_best": float(np.median([r["f_best"] for r in runs])) if runs else float("nan"),
        "s_per_iter_mean": float(np.mean([r["s_per_iter_mean"] for r in runs])) if runs else 0.0,
        "s_per_iter_max": float(max((r["s_per_iter_max"] for r in runs), default=0.0)),
        "wall_s": time.perf_counter() - t0,
    }


def format_benchmark(result: dict) -> str:
    """Small text table of a :func:`run_benchmark` result."""
    lines = [
        f"C-GLISp on {result['problem']} (optimum {result['f_opt']:.4f}, {result['max_evals']} "
        f"evaluations, {result['n_initial']} initial, infeasible pairs ranked by "
        f"{result['infeasible']})",
        f"{'seed':>4}  {'f_best':>10}  {'feasible':>8}  {'within 5%':>9}  {'s/iter':>7}  "
        f"{'max s':>6}  x_best",
    ]
    for r in result["runs"]:
        x = ", ".join(f"{v:.4f}" for v in r["x_best"])
        lines.append(
            f"{r['seed']:>4}  {r['f_best']:>10.4f}  {str(r['feasible']):>8}  "
            f"{str(r['success']):>9}  {r['s_per_iter_mean']:>7.3f}  {r['s_per_iter_max']:>6.3f}"
            f"  [{x}]"
        )
    lines.append(
        f"successes {result['successes']}/{result['n_runs']}, median f_best "
        f"{result['median_f_best']:.4f}, {result['s_per_iter_mean']:.3f} s/iteration "
        f"(max {result['s_per_iter_max']:.3f} s), wall {result['wall_s']:.1f} s"
    )
    return "\n".join(lines)


def print_benchmark(result: dict) -> None:
    """Print :func:`format_benchmark`."""
    print(format_benchmark(result))
