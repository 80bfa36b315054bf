"""C-GLISp: preference-based global optimisation under unknown constraints (ask/tell).

Zhu, Piga & Bemporad, "C-GLISp: Preference-based global optimization under unknown constraints
with applications to controller calibration", IEEE TCST 30(3), 2022; GLISp by Bemporad & Piga,
Machine Learning 110, 2021. Written from the papers and the public reference code ``glis``
(which no longer installs against current numpy/pyswarm/pyDOE and keeps its state in memory).

A person compares the candidate ``x`` with the current best, says which is better and whether
``x`` is feasible (e.g. stable) and satisfactory. The state is a pure function of the constructor
arguments and the answers, so a stored session replays exactly (:meth:`CGLISp.replay`).

Example
-------
>>> opt = CGLISp([0.0, 1.0], [10.0, 20.0], integer=[1], n_initial=4, max_evals=6, seed=1)
>>> x, best = opt.ask()             # best is None for the very first sample
>>> opt.tell(None)                  # nothing to compare with yet
>>> x, best = opt.ask()
>>> opt.tell(-1, feasible=True)     # x preferred to best
>>> bool(opt.best[1] == round(opt.best[1]))
True
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from wheelslip.errors import TunerError
from wheelslip.tune.acquisition import Acquisition, minimize_acquisition
from wheelslip.tune.design import Box, latin_hypercube
from wheelslip.tune.idw import TOL, adaptive_weight
from wheelslip.tune.labels import check_flag, check_preference_code
from wheelslip.tune.rbf import (
    Comparisons,
    calibrate_theta,
    fit_preferences,
    inverse_quadratic,
    matvec,
    sq_distances,
)


@dataclass(frozen=True)
class Answer:
    """One stored answer (plain data, e.g. a SQLite row).

    Attributes
    ----------
    x : tuple of float
        The sample shown, in user units (integer variables hold integral values).
    best : int or None
        Index in the history of the best sample it was compared with (None for the first).
    pref : int or None
        -1 ``x`` preferred, 0 about the same, +1 ``best`` preferred (None for the first).
    feasible, satisfactory : bool
        The person's labels of ``x``.
    """

    x: tuple[float, ...]
    best: int | None
    pref: int | None
    feasible: bool
    satisfactory: bool

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (lists, ints, bools) for JSON or SQL storage."""
        d = asdict(self)
        d["x"] = list(self.x)
        return d

    @classmethod
    def coerce(cls, a: Answer | Mapping[str, Any], where: str = "answer") -> Answer:
        """An :class:`Answer` from an Answer or a mapping with the same keys."""
        if isinstance(a, Answer):
            return a
        if not isinstance(a, Mapping):
            raise TunerError(
                f"{where}: expected an Answer or a mapping, received {type(a).__name__}"
            )
        missing = {"x", "best", "pref", "feasible", "satisfactory"} - set(a)
        if missing:
            raise TunerError(f"{where}: expected keys x, best, pref, feasible, satisfactory; "
                             f"missing {sorted(missing)}")
        best = a["best"]
        return cls(
            x=tuple(float(v) for v in a["x"]),
            best=None if best is None else int(best),
            pref=None if a["pref"] is None else check_preference_code(a["pref"], f"{where}.pref"),
            feasible=check_flag(a["feasible"], f"{where}.feasible"),
            satisfactory=check_flag(a["satisfactory"], f"{where}.satisfactory"),
        )


#: Calibration grid of three-run sessions: shapes within a factor 2 of the default (theta 1).
#: A pick of three is told as two pairwise rows, one of them between two samples the person
#: never saw side by side; with those rows the leave-one-out calibration chose wide surrogates
#: (theta 0.23 on a seed where the pairwise session chose 1.23) whose minimum lies far from
#: every sample, and the search then explored where nothing was good. This grid reaches the
#: target of benchmarks/time_halved.py in fewer questions than the reference grid (the figures:
#: docs/tuning.md, "A person's time halved").
THREE_RUN_THETAS = np.array([0.5, 0.63, 0.79, 1.0, 1.26, 1.58, 2.0])


class CGLISp:
    """Preference-based optimiser with unknown constraints (C-GLISp), ask/tell interface.

    ``second_exploration`` (class attribute) multiplies the exploration weight of a
    three-run question's second sample.

    Parameters
    ----------
    lower, upper : array_like, shape (n,)
        Bounds of the tuned parameters in user units (``lower < upper``).
    integer : iterable of int
        Indices of integer parameters (e.g. a prediction horizon); their bounds must be integral.
    log : iterable of int
        Indices of parameters searched on a logarithmic scale (positive bounds).
    n_initial : int
        Size of the Latin-hypercube initial design (>= 2).
    max_evals : int
        Budget: total number of samples shown, initial design included (>= n_initial).
    seed : int
        Seed (>= 0); with the answers it fixes every candidate.
    delta : float
        Exploration weight ``delta_E``; the feasibility and satisfaction weights default to
        ``delta`` and ``delta / 2`` and are adapted by cross-validation (reference defaults).
    sepvalue : float, optional
        Separation margin of strict preferences in the LP; default ``1 / max_evals``.
    eps_delta_f : float
        Lower bound on the surrogate range ``dF`` (reference ``epsDeltaF``).
    rbf_epsilon : float
        Base shape of the inverse quadratic RBF ``1 / (1 + (eps r)^2)`` in scaled units.
    calibrate : bool
        Recalibrate ``eps = rbf_epsilon * theta`` by leave-one-out cross-validation at
        ``n_initial`` and at 1/4, 1/2, 3/4 of the remaining budget.
    thetas : sequence of float, optional
        Calibration grid; default ``logspace(-1, 1, 11, endpoint=False)[:-1]`` (reference), and
        :data:`THREE_RUN_THETAS` with ``candidates = 3``.
    scale_delta : bool, optional
        C-GLISp's progress-scaled exploration term; default on when ``max_evals > 30``.
    start : array_like, shape (n,), optional
        Sample 0 in user units, in place of the design's first point (e.g. the configuration
        the tuning starts from: the best then leaves it only for a point preferred to it).
        Inside the bounds, integer variables integral.
    candidates : {2, 3}
        Runs shown per question: the best and ``candidates - 1`` new samples. With 3, the
        samples after sample 0 come in pairs (1-2, 3-4, ...) proposed together before either is
        answered: the first by the acquisition, the second by the acquisition with the first
        added to the exploration term as a pending sample (:meth:`ask_question`). The person
        picks the best of the three; that is told as two pairwise rows (``labels.pick_rows``):
        the first sample against the best or, when the second is picked, against the second
        (``tell(..., against_next=True)``), and the second against the best after that.
    """

    second_exploration: float = 1.0

    def __init__(
        self,
        lower,
        upper,
        *,
        integer: Iterable[int] = (),
        log: Iterable[int] = (),
        n_initial: int = 13,
        max_evals: int = 50,
        seed: int = 0,
        delta: float = 1.0,
        sepvalue: float | None = None,
        eps_delta_f: float = 1e-4,
        rbf_epsilon: float = 1.0,
        calibrate: bool = True,
        thetas: Sequence[float] | None = None,
        scale_delta: bool | None = None,
        candidates: int = 2,
        start: Sequence[float] | None = None,
    ) -> None:
        integer, log = tuple(integer), tuple(log)
        self._config = dict(
            lower=lower, upper=upper, integer=integer, log=log, n_initial=n_initial,
            max_evals=max_evals, seed=seed, delta=delta, sepvalue=sepvalue,
            eps_delta_f=eps_delta_f, rbf_epsilon=rbf_epsilon, calibrate=calibrate,
            thetas=thetas, scale_delta=scale_delta, candidates=candidates, start=start,
        )
        self.box = Box(lower, upper, integer, log)
        for name, v, lo in (("n_initial", n_initial, 2), ("seed", seed, 0)):
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo:
                raise TunerError(f"{name}: expected an integer >= {lo}, received {v!r}")
        if (
            isinstance(max_evals, bool)
            or not isinstance(max_evals, int | np.integer)
            or max_evals < n_initial
        ):
            raise TunerError(
                f"max_evals: expected an integer >= n_initial={n_initial}, received {max_evals!r}"
            )
        for name, val in (("delta", delta), ("eps_delta_f", eps_delta_f),
                          ("rbf_epsilon", rbf_epsilon)):
            if not (np.isfinite(val) and val > 0):
                raise TunerError(f"{name}: expected a positive number, received {val!r}")
        if isinstance(candidates, bool) or candidates not in (2, 3):
            raise TunerError(f"candidates: expected 2 or 3 runs per question, received "
                             f"{candidates!r}")
        if n_initial < candidates:
            raise TunerError(f"n_initial: expected at least candidates={candidates} samples (the "
                             f"first question shows initial-design points only), received "
                             f"{n_initial}")
        self.candidates = int(candidates)
        self.n_initial = int(n_initial)
        self.max_evals = int(max_evals)
        self.seed = int(seed)
        self.delta = float(delta)
        self.sepvalue = 1.0 / self.max_evals if sepvalue is None else float(sepvalue)
        if not (np.isfinite(self.sepvalue) and self.sepvalue > 0):
            raise TunerError(f"sepvalue: expected a positive number, received {sepvalue!r}")
        self.eps_delta_f = float(eps_delta_f)
        self.rbf_epsilon = float(rbf_epsilon)
        self.calibrate = bool(calibrate)
        if thetas is None and self.candidates == 3:
            self.thetas = THREE_RUN_THETAS
        elif thetas is None:
            self.thetas = np.logspace(-1.0, 1.0, 11, endpoint=False)[:-1]
        else:
            self.thetas = np.asarray(thetas, dtype=float).ravel()
            if self.thetas.size == 0 or not np.all(np.isfinite(self.thetas) & (self.thetas > 0)):
                raise TunerError(f"thetas: expected positive numbers, received {thetas!r}")
        self.scale_delta = self.max_evals > 30 if scale_delta is None else bool(scale_delta)
        n, rest = self.n_initial, self.max_evals - self.n_initial
        self.calibration_steps = tuple(
            sorted({n + int(round(q * rest)) for q in (0.0, 0.25, 0.5, 0.75)})
        )

        self._design = latin_hypercube(self.box, self.n_initial, np.random.default_rng(self.seed))
        if start is not None:
            self._design[0] = self._start(start)
        self._x: list[np.ndarray] = []  # samples in user units (canonical values)
        self._s: list[np.ndarray] = []  # the same samples scaled
        self._feasible: list[bool] = []
        self._satisfactory: list[bool] = []
        self._strict: list[tuple[int, int]] = []  # (preferred, other)
        self._equal: list[tuple[int, int]] = []
        self._ibest: int | None = None
        self._deferred: tuple[int, int] | None = None  # (sample, pref) against the next one
        self._itheta = int(np.argmin(np.abs(self.thetas - 1.0)))
        # the not yet told samples of the current question (scaled), computed lazily
        self._pending: list[np.ndarray] = []
        self.history: list[Answer] = []
        #: per active sample: seconds spent in calibration, surrogate fit and acquisition
        self.timings: list[dict[str, float]] = []

    def _start(self, start: Sequence[float]) -> np.ndarray:
        """``start`` scaled; TunerError off the bounds or the integer grid."""
        x = np.asarray(start, dtype=float).ravel()
        if x.shape != self.box.lower.shape or not np.all(np.isfinite(x)):
            raise TunerError(f"start: expected {self.box.dim} finite values, received {start!r}")
        for i in range(x.size):
            lo, hi = self.box.lower[i], self.box.upper[i]
            if not lo <= x[i] <= hi or (self.box.integer[i] and x[i] != round(x[i])):
                kind = "an integer " if self.box.integer[i] else "a value "
                raise TunerError(f"start[{i}]: expected {kind}in [{lo:g}, {hi:g}], received "
                                 f"{x[i]:g}")
        return self.box.project(self.box.to_unit(x))

    # ------------------------------------------------------------------ public API
    @property
    def n_evals(self) -> int:
        """Number of samples told so far."""
        return len(self._x)

    @property
    def done(self) -> bool:
        """True once ``max_evals`` samples have been told."""
        return len(self._x) >= self.max_evals

    @property
    def best(self) -> np.ndarray | None:
        """Current best sample in user units (None before the first answer)."""
        return None if self._ibest is None else self._x[self._ibest].copy()

    @property
    def best_index(self) -> int | None:
        """Index of the current best sample in :attr:`history`."""
        return self._ibest

    @property
    def theta(self) -> float:
        """Current RBF shape scale (``eps = rbf_epsilon * theta``)."""
        return float(self.thetas[self._itheta])

    def ask(self) -> tuple[np.ndarray, np.ndarray | None]:
        """Next candidate and the current best, both in user units.

        Calling ``ask`` again before ``tell`` returns the same pair.
        """
        if self.done:
            raise TunerError(
                f"ask: budget max_evals={self.max_evals} used up; start a new optimiser with a "
                f"larger max_evals and replay the answers"
            )
        return self.box.from_unit(self._candidate()), self.best

    def ask_question(self) -> tuple[list[np.ndarray], np.ndarray | None]:
        """The samples of the current question not yet told (user units), and the best.

        With ``candidates=2`` one sample; with 3, two (one after the first is told). Tell them
        in this order: the first against the best, the next against the best after that.
        """
        self.ask()
        return [self.box.from_unit(s) for s in self._pending], self.best

    def question_of(self, sample: int) -> int:
        """Question (1-based) in which ``sample`` is shown; sample 0 belongs to question 1."""
        return max(1, (sample - 1) // (self.candidates - 1) + 1)

    def tell(self, pref: int | None, feasible: bool = True, satisfactory: bool = True, *,
             against_next: bool = False) -> None:
        """Record the answer about the candidate returned by :meth:`ask`.

        Parameters
        ----------
        pref : {-1, 0, 1} or None
            -1 candidate preferred to the best, 0 about the same, +1 best preferred; ignored
            (may be None) for the first sample.
        feasible, satisfactory : bool
            Labels of the candidate (e.g. stable; acceptable).
        against_next : bool
            ``pref`` compares the candidate with the next sample of its three-run question
            (told next) instead of the best (``candidates=3``, first sample of a question).
        """
        if self.done:
            raise TunerError(f"tell: budget max_evals={self.max_evals} used up; answer not stored")
        if pref is not None or self._x:
            pref = check_preference_code(pref)
        feasible = check_flag(feasible, "feasible")
        satisfactory = check_flag(satisfactory, "satisfactory")
        if against_next and not self._pairs_with_next(len(self._x)):
            raise TunerError(f"tell: against_next is for the first new sample of a three-run "
                             f"question; sample {len(self._x)} is not one")
        x = self.box.from_unit(self._candidate())
        self._record(x, pref if self._x else None, feasible, satisfactory,
                     len(self._x) + 1 if against_next else None)

    def _pairs_with_next(self, k: int) -> bool:
        """True when sample ``k`` and ``k + 1`` are the two new samples of one question."""
        return self.candidates == 3 and k >= 1 and (k - 1) % 2 == 0 and k + 1 < self.max_evals

    def replay(self, answers: Iterable[Answer | Mapping[str, Any]], *, verify: bool = False):
        """Rebuild the state from stored answers (e.g. after a crash); returns ``self``.

        The optimiser must be fresh. Initial-design points are always checked against this
        optimiser's design (a different seed, bounds or ``n_initial`` is refused). Active samples
        are taken as stored; with ``verify=True`` each is recomputed and must match bit for bit.
        On any error the optimiser is left unchanged.
        """
        if self._x:
            raise TunerError(
                f"replay: expected a fresh optimiser, this one already holds {len(self._x)} answers"
            )
        new = CGLISp(**self._config)
        for k, raw in enumerate(answers):
            where = f"answers[{k}]"
            a = Answer.coerce(raw, where)
            x = np.asarray(a.x, dtype=float)
            if x.shape != (new.box.dim,):
                raise TunerError(f"{where}.x: expected {new.box.dim} values, received {x.size}")
            if new.done:
                raise TunerError(f"{where}: more answers than max_evals={new.max_evals}")
            if k < new.n_initial or verify:
                expected = new.box.from_unit(new._candidate())
                if not np.array_equal(x, expected):
                    raise TunerError(
                        f"{where}.x: expected the optimiser's sample {expected.tolist()}, received "
                        f"{x.tolist()} (different seed, bounds, options or version?)"
                    )
            elif not np.array_equal(new.box.from_unit(new.box.to_unit(x)), x):
                raise TunerError(
                    f"{where}.x: expected a point inside the bounds with integral integer "
                    f"variables, received {x.tolist()}"
                )
            against = None
            if k > 0:
                if a.best == k + 1 and new._pairs_with_next(k):
                    against = k + 1  # compared with the other new sample of its question
                elif a.best != new._ibest:
                    raise TunerError(f"{where}.best: expected {new._ibest}, received {a.best}")
                if a.pref is None:
                    raise TunerError(f"{where}.pref: expected -1, 0 or +1, received None")
            new._record(x, a.pref if k > 0 else None, a.feasible, a.satisfactory, against)
        self.__dict__.update(new.__dict__)
        return self

    # ------------------------------------------------------------------ internals
    def _candidate(self) -> np.ndarray:
        """Scaled candidate for the next sample (cached until the next answer)."""
        if not self._pending:
            self._pending = self._question_samples()
        return self._pending[0]

    def _question_samples(self) -> list[np.ndarray]:
        """Scaled samples of the current question from sample ``len(self._x)`` on.

        A question's samples are all proposed from the state before its first answer; when
        the state already holds part of the question (a replay that stopped inside it), that
        state is rebuilt from the history.
        """
        k = len(self._x)
        step = self.candidates - 1
        start = 0 if k == 0 else k - (k - 1) % step
        if start < k:
            before = CGLISp(**self._config).replay(self.history[:start])
            return before._question_samples()[k - start:]
        end = min(1 if k == 0 else start + step, self.max_evals)
        out: list[np.ndarray] = []
        for j in range(start, end):
            out.append(self._design[j] if j < self.n_initial else self._acquire(out))
        return out

    def _record(self, x: np.ndarray, pref: int | None, feasible: bool, sat: bool,
                against: int | None = None) -> None:
        k = len(self._x)
        best_before = self._ibest if against is None else against
        if k == 0:
            self._ibest = 0
        elif against is not None:  # about sample k + 1, added once that one is recorded
            self._deferred = (k, check_preference_code(pref))
        elif pref == -1:  # the person decides; labels do not override the preference
            self._strict.append((k, self._best()))
            self._ibest = k
        elif pref == 1:
            self._strict.append((self._best(), k))
        else:
            self._equal.append((k, self._best()))
        if self._deferred is not None and self._deferred[0] == k - 1 and against is None:
            j, p = self._deferred  # sample j against this one: +1 this one preferred
            if p == 1:
                self._strict.append((k, j))
            elif p == -1:
                self._strict.append((j, k))
            else:
                self._equal.append((j, k))
            self._deferred = None
        x = np.array(x, dtype=float)
        self._x.append(x)
        self._s.append(self.box.to_unit(x))
        self._feasible.append(feasible)
        self._satisfactory.append(sat)
        self.history.append(Answer(tuple(float(v) for v in x), best_before, pref, feasible, sat))
        if self._pending and np.array_equal(self.box.from_unit(self._pending[0]), x):
            self._pending = self._pending[1:]
        else:
            self._pending = []
        n = len(self._x)
        t_cal = 0.0
        if self.calibrate and n in self.calibration_steps and n < self.max_evals:
            t0 = time.perf_counter()
            S = np.array(self._s)
            self._itheta = calibrate_theta(
                sq_distances(S, S), self._comparisons(), self.rbf_epsilon, self.thetas,
                self.sepvalue,
            )
            t_cal = time.perf_counter() - t0
        if n >= self.n_initial and n < self.max_evals:
            self.timings.append({"n": n, "calibration": t_cal, "fit": 0.0, "acquisition": 0.0})

    def _best(self) -> int:
        """Index of the best sample; an error before the first answer."""
        if self._ibest is None:
            raise TunerError("no sample answered yet: there is no best sample")
        return self._ibest

    def _comparisons(self) -> Comparisons:
        return Comparisons.from_lists(self._strict, self._equal, self._best())

    def surrogate(self, pending: Sequence[np.ndarray] = ()) -> Acquisition:
        """Acquisition (with its surrogate) built from the answers so far (scaled units);
        ``pending`` samples (proposed, not answered) count in the exploration term only."""
        S = np.array(self._s)
        n = len(S)
        r2 = sq_distances(S, S)
        eps = self.rbf_epsilon * self.theta
        M = inverse_quadratic(r2, eps)
        beta = fit_preferences(M, self._comparisons(), self.sepvalue)
        fh = matvec(M, beta)
        dF = max(float(fh.max() - fh.min()), self.eps_delta_f)
        feas = np.array(self._feasible, dtype=float)
        sat = np.array(self._satisfactory, dtype=float)
        ib = self._best()
        d_best = np.delete(r2[ib], ib)
        best_density = 0.0 if np.any(d_best < TOL) else float(np.sum(1.0 / d_best))
        return Acquisition(
            samples=S, beta=beta, eps=eps, dF=dF,
            delta_e=self.delta * (self.second_exploration if len(pending) else 1.0),
            delta_g=adaptive_weight(r2, feas, self.delta),
            delta_s=adaptive_weight(r2, sat, self.delta / 2.0),
            feasible=feas, satisfactory=sat, scale=self.scale_delta,
            progress=(n - 1) / self.max_evals, best_density=best_density,
            pending=np.array(pending, dtype=float).reshape(len(pending), self.box.dim),
        )

    def _acquire(self, pending: Sequence[np.ndarray] = ()) -> np.ndarray:
        t0 = time.perf_counter()
        acq = self.surrogate(pending)
        t1 = time.perf_counter()
        key = [self.seed, len(self._x)] + ([len(pending)] if pending else [])
        rng = np.random.default_rng(key)
        s = minimize_acquisition(acq, self.box, rng)
        t2 = time.perf_counter()
        if self.timings and self.timings[-1]["n"] == len(self._x):
            t = self.timings[-1]
            if pending:
                t.update(fit=t["fit"] + t1 - t0, acquisition=t["acquisition"] + t2 - t1)
            else:
                t.update(fit=t1 - t0, acquisition=t2 - t1)
        return s

    def iteration_seconds(self) -> np.ndarray:
        """Seconds per active iteration (calibration + surrogate fit + acquisition)."""
        return np.array(
            [t["calibration"] + t["fit"] + t["acquisition"] for t in self.timings
             if t["acquisition"] > 0.0]
        )
