"""What a tuning session is about (stored in its file, checked on every resume), and one
comparison to show."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from wheelslip.errors import TunerError
from wheelslip.tune.cglisp import CGLISp
from wheelslip.tune.defaults import (
    DEFAULT_CONTROLLER,
    DEFAULT_INTEGER,
    DEFAULT_LOWER,
    DEFAULT_SCENARIO,
    DEFAULT_UPPER,
    PARAMETERS,
)
from wheelslip.tune.evaluate import EvalSpec
from wheelslip.tune.robustness import Perturbation
from wheelslip.tune.robustness import from_meta as robustness_from_meta


@dataclass(frozen=True)
class SessionSpec:
    """What a session is about; stored in the file and checked on every resume.

    Attributes
    ----------
    lower, upper : tuple of float
        Bounds of ``names`` in user units (``lower < upper``).
    integer : tuple of int
        Indices of integer variables.
    scenario, seed, duration, controller, config_path
        The runs (see :class:`~wheelslip.tune.evaluate.EvalSpec`).
    iterations : int
        Number of comparisons (``iterations + 1`` samples).
    n_initial : int
        Size of the optimiser's initial design.
    names : tuple of str
        Names of the variables (configuration paths; ``P``, ``Q``, ``N`` for the MPC's).
    log : tuple of int
        Indices of the log-scaled variables.
    extra_scenarios : tuple of str
        Further manoeuvres shown (and judged) with ``scenario`` in every comparison.
    candidates : {2, 3}
        Runs per question: the best and one new candidate (2, the paper's), or the best and two
        (3; each question then adds two samples, ``2 * iterations + 1`` in all).
    robustness : tuple of Perturbation
        The robustness set: perturbed runs of every candidate; one that loses the car is
        infeasible (:mod:`wheelslip.tune.robustness`; none in files of earlier versions).
    start : tuple of float or None
        Sample 0: the values ``config_path`` runs with (``wheelslip tune`` starts there, so the
        best leaves the configuration only for a point preferred to it); None: the initial
        design's first point (the paper's procedure, and files of earlier versions).
    """

    lower: tuple[float, ...] = DEFAULT_LOWER
    upper: tuple[float, ...] = DEFAULT_UPPER
    integer: tuple[int, ...] = DEFAULT_INTEGER
    scenario: str = DEFAULT_SCENARIO
    seed: int = 0
    iterations: int = 50
    n_initial: int = 13
    duration: float | None = None
    controller: str = DEFAULT_CONTROLLER
    config_path: str | None = None
    names: tuple[str, ...] = PARAMETERS
    log: tuple[int, ...] = ()
    extra_scenarios: tuple[str, ...] = ()
    candidates: int = 2
    robustness: tuple[Perturbation, ...] = ()
    start: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        lo = tuple(float(v) for v in self.lower)
        hi = tuple(float(v) for v in self.upper)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "integer", tuple(sorted(int(i) for i in self.integer)))
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "log", tuple(sorted(int(i) for i in self.log)))
        object.__setattr__(self, "extra_scenarios", tuple(self.extra_scenarios))
        if self.start is not None:
            object.__setattr__(self, "start", tuple(float(v) for v in self.start))
        runs = tuple(p if isinstance(p, Perturbation) else Perturbation.from_dict(p)
                     for p in self.robustness)
        object.__setattr__(self, "robustness", runs)
        if len({p.name for p in runs}) != len(runs):
            raise TunerError(f"robustness: expected distinct run names, received "
                             f"{', '.join(p.name for p in runs)}")
        if not (len(lo) == len(hi) == len(self.names)):
            raise TunerError(f"bounds: expected {len(self.names)} lower and upper values "
                             f"({', '.join(self.names)}), received {len(lo)} and {len(hi)}")
        for name, a, b in zip(self.names, lo, hi, strict=True):
            if not (math.isfinite(a) and math.isfinite(b)) or a >= b:
                raise TunerError(f"bounds of {name}: expected finite lower < upper, received "
                                 f"lower={a:g}, upper={b:g}")
        for i in self.integer:
            if not 0 <= i < len(lo):
                raise TunerError(f"integer: expected indices in 0..{len(lo) - 1}, received {i}")
            if lo[i] != round(lo[i]) or hi[i] != round(hi[i]):
                raise TunerError(f"bounds of {self.names[i]}: an integer variable needs integral "
                                 f"bounds, received {lo[i]:g}..{hi[i]:g}")
        for name, v, least in (("iterations", self.iterations, 1), ("n_initial", self.n_initial, 2),
                               ("seed", self.seed, 0)):
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < least:
                raise TunerError(f"{name}: expected an integer >= {least}, received {v!r}")
        if isinstance(self.candidates, bool) or self.candidates not in (2, 3):
            raise TunerError(f"candidates: expected 2 or 3 runs per question, received "
                             f"{self.candidates!r}")
        if self.n_initial > self.max_evals:
            raise TunerError(f"n_initial: expected at most {self.max_evals} samples (the "
                             f"session's budget), received {self.n_initial}")
        if self.n_initial < self.candidates:
            raise TunerError(f"n_initial: expected at least candidates={self.candidates} samples "
                             f"(question 1 shows initial-design points only), received "
                             f"{self.n_initial}")
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0):
            raise TunerError(f"duration: expected a positive number of seconds, received "
                             f"{self.duration!r}")

    @property
    def max_evals(self) -> int:
        """Samples shown: sample 0 and ``candidates - 1`` new ones per question."""
        return 1 + (self.candidates - 1) * self.iterations

    @property
    def eval_spec(self) -> EvalSpec:
        """The runs' specification."""
        return EvalSpec(self.scenario, self.seed, self.duration, self.controller, self.config_path,
                        self.names, self.integer, self.extra_scenarios, self.robustness)

    def optimizer(self) -> CGLISp:
        """A fresh optimiser for this session."""
        return CGLISp(self.lower, self.upper, integer=self.integer, log=self.log,
                      n_initial=self.n_initial,
                      max_evals=self.max_evals, seed=self.seed, candidates=self.candidates,
                      start=self.start)

    def to_meta(self) -> dict[str, Any]:
        """JSON-ready dict (lists for tuples)."""
        d = asdict(self)
        d["robustness"] = [p.to_dict() for p in self.robustness]
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_meta(cls, meta: dict[str, Any]) -> SessionSpec:
        """The spec stored in a session's meta table."""
        kw = {k: meta[k] for k in cls.__dataclass_fields__ if k in meta}
        for k in ("lower", "upper", "integer", "names", "log", "extra_scenarios", "start"):
            if kw.get(k) is not None:
                kw[k] = tuple(kw[k])
        kw["robustness"] = robustness_from_meta(kw.get("robustness"))
        return cls(**kw)


#: Fields of SessionSpec a resume must match (when given), with the option that sets them.
CHECKED_FIELDS = {
    "names": "--param", "lower": "--param/--bounds", "upper": "--param/--bounds",
    "integer": "--param :int", "log": "--param :log",
    "scenario": "--scenario", "extra_scenarios": "--scenario (repeated)", "seed": "--seed",
    "iterations": "--iterations",
    "n_initial": "--n-initial", "duration": "--duration", "controller": "controller",
    "config_path": "--config", "candidates": "--candidates", "robustness": "--robustness",
}


@dataclass(frozen=True)
class Comparison:
    """One comparison to show.

    Attributes
    ----------
    k : int
        Number of the comparison, 1..iterations.
    a, b : ndarray
        A: the current best (sample ``a_index``); B: the new candidate (sample ``b_index``).
    a_labels : tuple of bool or None
        Stored (feasible, satisfactory) of A; None for comparison 1, where A is labelled too.
    c, c_index : ndarray and int, or None
        The second new candidate of a three-run question (sample ``b_index + 1``); None with
        two runs per question.
    """

    k: int
    a: np.ndarray
    b: np.ndarray
    a_index: int
    b_index: int
    a_labels: tuple[bool, bool] | None
    c: np.ndarray | None = None
    c_index: int | None = None

    @property
    def xs(self) -> tuple[np.ndarray, ...]:
        """The runs shown: (A, B) or (A, B, C)."""
        return (self.a, self.b) if self.c is None else (self.a, self.b, self.c)
