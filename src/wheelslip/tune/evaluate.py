"""Candidate -> closed-loop run -> metrics and small plot-ready arrays, with prefetching.

The tuned parameters are by default the MPC's ``P``, ``Q`` (weights on the slip velocity) and
``N`` (prediction horizon, samples); any numeric configuration field can be tuned
(:mod:`wheelslip.tune.params`). A candidate is simulated on the tuning manoeuvre with the
``mpc-esc`` stack; a run that diverges is an unstable (infeasible) candidate, not an error.

:class:`Evaluator` runs simulations in a pool of worker processes (the closed loop is a Python
loop, so threads would not run in parallel) and caches results by parameter values.
:class:`TuningLoop` drives a :class:`~wheelslip.tune.session.TuningSession` for an interactive
interface: while the person looks at comparison ``k`` it simulates what comparison ``k + 1``
can already be known to need, and speculatively computes the optimiser's next candidate for each
of the three possible preferences so the next pair is usually ready when the answer arrives.
"""

from __future__ import annotations

import copy
import multiprocessing
import queue
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from wheelslip.errors import SimulationDiverged, TunerError

#: Names of the tuned parameters, in the optimiser's order.
PARAMETERS = ("P", "Q", "N")
#: Default bounds (user units). P, Q: weights on the slip velocity; N: horizon in samples.
#: Linear scaling, as the paper's round values 250/250/1450 suggest; N is an integer.
DEFAULT_LOWER = (1.0, 1.0, 10.0)
DEFAULT_UPPER = (1000.0, 1000.0, 2000.0)
DEFAULT_INTEGER = (2,)
#: The paper's result after 50 C-GLISp iterations.
PAPER_VALUES = (250.0, 250.0, 1450.0)
DEFAULT_SCENARIO = "paper-tuning-manoeuvre"
DEFAULT_CONTROLLER = "mpc-esc"
#: Channels sent to the interfaces (decimated): the paper's slip of both rear wheels and its
#: reference, motor torque (actual, commanded, driver request), road friction, activity, speed.
TRACE_CHANNELS = (
    "kappa_RL", "kappa_RR", "kappa_ref", "motor_torque", "motor_torque_cmd", "torque_request",
    "mu_RL", "mu_RR", "ctrl_active", "vx",
)  # fmt: skip
#: Largest number of points per trace sent to an interface.
MAX_TRACE_POINTS = 1000
#: Cut-off of the high-pass filter of the oscillation index (Hz).
OSCILLATION_CUTOFF_HZ = 10.0

#: Metrics shown next to the plots (key, label, scale to display units, unit).
KEY_METRICS = (
    ("slip_rms_error", "slip RMS error", 100.0, "pp"),
    ("overshoot_onset_pp", "overshoot at onset", 1.0, "pp"),
    ("overshoot_mu_change_pp", "overshoot after mu change", 1.0, "pp"),
    ("settling_time_s", "settling time", 1.0, "s"),
    ("torque_rate_rms_Nmps", "torque-rate RMS", 1.0, "N m/s"),
    ("oscillation_index", "oscillation index", 100.0, "% of T_max"),
)


@dataclass(frozen=True)
class EvalSpec:
    """Everything besides the candidate that fixes a run.

    Attributes
    ----------
    scenario : str
        Registered scenario name.
    seed : int
        Sensor-noise seed.
    duration : float or None
        Override of the scenario's duration (s).
    controller : str
        Controller stack the candidate parameters go into.
    config_path : str or None
        TOML configuration the candidate overrides are merged into (package defaults if None).
    names : tuple of str
        Tuned parameters (see :mod:`wheelslip.tune.params`), in the candidate's order.
    integer : tuple of int
        Indices of the integer parameters.
    extra_scenarios : tuple of str
        Further manoeuvres run with every candidate and shown next to ``scenario``.
    """

    scenario: str = DEFAULT_SCENARIO
    seed: int = 0
    duration: float | None = None
    controller: str = DEFAULT_CONTROLLER
    config_path: str | None = None
    names: tuple[str, ...] = PARAMETERS
    integer: tuple[int, ...] = DEFAULT_INTEGER
    extra_scenarios: tuple[str, ...] = ()


def candidate_overrides(x: Sequence[float], names: Sequence[str] = PARAMETERS,
                        integer: Sequence[int] = DEFAULT_INTEGER) -> dict[str, Any]:  # fmt: skip
    """Configuration overrides that put candidate ``x`` (values of ``names``) into the
    configuration (default: the MPC's P, Q, N)."""
    from wheelslip.tune.params import overrides

    return overrides(names, x, integer)


@dataclass
class Evaluation:
    """One simulated candidate.

    Attributes
    ----------
    x : tuple of float
        Candidate (values of the tuned parameters).
    metrics : dict
        Closed-loop metrics (``wheelslip.sim.metrics.compute_metrics`` plus
        ``oscillation_index``); empty when the run diverged.
    diverged : str or None
        The divergence message, or None for a run that finished.
    traces : dict of ndarray
        Decimated time series (``t`` in s, slips as fractions in the paper's definition,
        torques in N m, friction, speed in m/s); :meth:`to_dict` gives plain lists.
    seconds : float
        Wall time of the simulation (s).
    scenario : str
        The manoeuvre of this run.
    others : list of Evaluation
        Runs of the same candidate on the further manoeuvres (``EvalSpec.extra_scenarios``).
    """

    x: tuple[float, ...]
    metrics: dict[str, Any]
    diverged: str | None
    traces: dict[str, np.ndarray] = field(default_factory=dict)
    seconds: float = 0.0
    scenario: str = ""
    others: list[Evaluation] = field(default_factory=list)

    @property
    def parts(self) -> list[Evaluation]:
        """This run and the runs on the further manoeuvres."""
        return [self, *self.others]

    @property
    def finished(self) -> bool:
        """True when no run (of any manoeuvre) diverged."""
        return all(p.diverged is None for p in self.parts)

    def stored_metrics(self) -> dict[str, Any]:
        """Metrics to store with the answer: this run's, and the further manoeuvres' by name."""
        if not self.others:
            return dict(self.metrics)
        return {**self.metrics, "manoeuvres": {o.scenario: o.metrics for o in self.others}}

    def to_dict(self, traces: bool = True) -> dict[str, Any]:
        """Plain dict for JSON (optionally without the traces)."""
        d = {"x": list(self.x), "metrics": self.metrics, "diverged": self.diverged,
             "seconds": self.seconds, "scenario": self.scenario}  # fmt: skip
        if traces:
            d["traces"] = {k: np.asarray(v).tolist() for k, v in self.traces.items()}
        if self.others:
            d["others"] = [o.to_dict(traces) for o in self.others]
        return d


def oscillation_index(torque_cmd: np.ndarray, active: np.ndarray, ts: float,
                      torque_max: float) -> float:
    """RMS of the motor-torque command above ``OSCILLATION_CUTOFF_HZ`` while the slip controller
    is active, as a fraction of the largest drive torque (0 for a smooth command).

    The ESC perturbation (1 Hz) and the driver's steps are below the cut-off; a controller that
    chatters or rings puts its energy above it.
    """
    from scipy.signal import butter, sosfiltfilt

    if active.sum() < 2 or torque_cmd.size < 20:
        return 0.0
    nyq = 0.5 / ts
    sos = butter(2, min(OSCILLATION_CUTOFF_HZ / nyq, 0.99), btype="highpass", output="sos")
    hp = sosfiltfilt(sos, torque_cmd)
    return float(np.sqrt(np.mean(hp[active] ** 2)) / torque_max)


@lru_cache(maxsize=8)
def _base_config(config_path: str | None, x: tuple[float, ...], names: tuple[str, ...],
                 integer: tuple[int, ...]):  # fmt: skip
    from wheelslip.sim.config import load_config

    return load_config(config_path, overrides=candidate_overrides(x, names, integer))


def evaluate(x: Sequence[float], spec: EvalSpec = EvalSpec()) -> Evaluation:
    """Simulate candidate ``x`` (values of ``spec.names``) and compute its metrics and traces.

    A :class:`~wheelslip.errors.SimulationDiverged` run is returned as an Evaluation with
    ``diverged`` set (an unstable candidate), not raised.
    """
    from wheelslip.sim.metrics import compute_metrics, paper_kappa
    from wheelslip.sim.runner import simulate

    x = tuple(float(v) for v in x)
    if spec.extra_scenarios:
        from dataclasses import replace

        first = evaluate(x, replace(spec, extra_scenarios=()))
        first.others = [evaluate(x, replace(spec, scenario=sc, extra_scenarios=()))
                        for sc in spec.extra_scenarios]  # fmt: skip
        return first
    cfg = _base_config(spec.config_path, x, tuple(spec.names), tuple(spec.integer))
    t0 = time.perf_counter()
    try:
        res = simulate(spec.scenario, controller=spec.controller, config=cfg, seed=spec.seed,
                       duration=spec.duration)  # fmt: skip
    except SimulationDiverged as err:
        return Evaluation(x, {}, str(err), {}, time.perf_counter() - t0, spec.scenario)
    metrics = compute_metrics(res, cfg)
    active = res["ctrl_active"] > 0.5
    metrics["oscillation_index"] = oscillation_index(
        res["motor_torque_cmd"], active, res.meta["ts"], cfg.vehicle.motor.torque_max
    )
    step = max(1, int(np.ceil(res.t.size / MAX_TRACE_POINTS)))
    chans = {"t": res.t}
    for name in TRACE_CHANNELS:
        if name in ("kappa_RL", "kappa_RR"):
            chans[name] = paper_kappa(res, name[-2:])
        elif name in res.channels:
            chans[name] = res[name]
    traces = {k: np.ascontiguousarray(v[::step]) for k, v in chans.items()}
    return Evaluation(x, metrics, None, traces, time.perf_counter() - t0, spec.scenario)


def _warm_up(spec: EvalSpec) -> None:
    """Worker initialiser: ignore Ctrl-C (the terminal sends it to the whole process group; the
    parent stops the workers itself), then import and JIT-load the simulator (a 0.1 s run)."""
    import os
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()

    def _watch() -> None:  # the parent killed (even kill -9): do not linger as an orphan
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(0)

    threading.Thread(target=_watch, name="parent-watch", daemon=True).start()
    try:
        evaluate(DEFAULT_UPPER, EvalSpec(spec.scenario, spec.seed, 0.1, spec.controller,
                                         spec.config_path))  # fmt: skip
    except Exception:  # noqa: BLE001 - a warm-up failure shows up again, clearly, in the real run
        pass


def _done(value: Any) -> Future:
    f: Future = Future()
    f.set_result(value)
    return f


def _call(fn: Callable, *args: Any) -> Future:
    f: Future = Future()
    try:
        f.set_result(fn(*args))
    except BaseException as err:  # noqa: BLE001 - delivered to whoever waits on the future
        f.set_exception(err)
    return f


class Evaluator:
    """Simulates candidates, in worker processes (``workers > 0``) or inline, caching results.

    Parameters
    ----------
    spec : EvalSpec
        Scenario, seed, duration, controller and configuration of every run.
    workers : int
        Worker processes (0: run inline in the calling thread, deterministic and simple).
    """

    def __init__(self, spec: EvalSpec = EvalSpec(), workers: int = 0) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
            raise TunerError(f"workers: expected an integer >= 0, received {workers!r}")
        self.spec = spec
        self.workers = workers
        #: evaluations kept (least recently used dropped; about 0.1 MB each)
        self.max_cached = 256
        self._lock = threading.Lock()
        self._cache: OrderedDict[tuple[float, ...], Future] = OrderedDict()
        self._pool: ProcessPoolExecutor | None = None
        if workers:
            # spawn: the web server has threads, and forking a threaded process is unsafe
            self._pool = ProcessPoolExecutor(
                workers, mp_context=multiprocessing.get_context("spawn"),
                initializer=_warm_up, initargs=(spec,),
            )  # fmt: skip

    @staticmethod
    def key(x: Sequence[float]) -> tuple[float, ...]:
        """Cache key of a candidate."""
        return tuple(float(v) for v in x)

    def submit(self, x: Sequence[float]) -> Future:
        """Start simulating ``x`` (once; later calls return the same future)."""
        k = self.key(x)
        with self._lock:
            f = self._cache.get(k)
            if f is None or f.cancelled():
                if self._pool is None:
                    f = _call(evaluate, k, self.spec)
                else:
                    f = self._pool.submit(evaluate, k, self.spec)
                self._cache[k] = f
            self._cache.move_to_end(k)  # least recently used first; the best stays in use
            while len(self._cache) > self.max_cached:
                old = next(iter(self._cache))
                if not self._cache[old].done():
                    break
                del self._cache[old]
            return f

    def result(self, x: Sequence[float], timeout: float | None = None) -> Evaluation:
        """The evaluation of ``x`` (simulated now unless cached or running)."""
        return self.submit(x).result(timeout)

    def cached(self, x: Sequence[float]) -> bool:
        """True when the evaluation of ``x`` is finished and cached."""
        f = self._cache.get(self.key(x))
        return f is not None and f.done() and not f.cancelled()

    def call(self, fn: Callable, *args: Any) -> Future:
        """Run ``fn(*args)`` on the pool (inline without workers); ``fn`` must be picklable."""
        if self._pool is None:
            return _call(fn, *args)
        return self._pool.submit(fn, *args)

    def close(self) -> None:
        """Stop the workers (pending work is cancelled)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> Evaluator:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def default_labels(ev: Evaluation) -> tuple[bool, bool]:
    """Labels an interface proposes before the person changes them: (feasible, satisfactory) =
    (run finished, run finished)."""
    return ev.finished, ev.finished


def _speculate(opt: Any, rows: list[tuple[int | None, bool, bool]]):
    """Worker: tell ``opt`` the hypothetical answers ``rows`` and compute its next candidate."""
    for pref, feasible, satisfactory in rows:
        opt.tell(pref, feasible=feasible, satisfactory=satisfactory)
    if not opt.done:
        opt.ask()
    return opt


class TuningLoop:
    """Runs a session for an interactive interface, with prefetching (thread-safe).

    While comparison ``k`` is shown, the loop simulates both its candidates, then for each of the
    three possible preferences (with the proposed labels of the candidates) computes the
    optimiser's next candidate in a worker and simulates it. When the person's answer matches
    a speculation, the answer is committed and the already advanced optimiser is adopted (its
    history is checked against the committed answers), so the next pair is shown at once.
    Otherwise the next candidate is computed after the commit.

    Parameters
    ----------
    session : TuningSession
    evaluator : Evaluator
    speculate : bool
        Prefetch the next comparison (off: compute everything after each answer).
    """

    def __init__(self, session, evaluator: Evaluator, *, speculate: bool = True) -> None:
        self.session = session
        self.evaluator = evaluator
        self.speculate = speculate
        self._lock = threading.RLock()
        self._spec: dict[tuple, Future] = {}
        self._spec_for: int | None = None
        #: seconds from each answer to the moment the next pair was ready to show
        self.waits: list[float] = []
        self._wait_lock = threading.Lock()
        self._waited: set[int] = set()
        # Pool callbacks run on the executor's own thread, which must never block on our lock
        # (the answering thread may hold it while waiting for a pool result): they only put
        # work on this queue, which one daemon thread executes.
        self._tasks: queue.SimpleQueue = queue.SimpleQueue()
        self._closed = False
        self._worker = threading.Thread(target=self._run_tasks, name="tuning-prefetch",
                                        daemon=True)  # fmt: skip
        self._worker.start()
        with self._lock:
            self._prepare(None)

    # ---------------------------------------------------------------- state
    def comparison(self):
        """The comparison being shown (None when the session is done)."""
        with self._lock:
            return self.session.current()

    def evaluations(self, timeout: float | None = None) -> tuple[Evaluation, Evaluation]:
        """Evaluations of the current pair (A, B), waiting up to ``timeout`` seconds."""
        comp = self.comparison()
        if comp is None:
            raise TunerError("session: all comparisons answered, nothing to evaluate")
        fa, fb = self.evaluator.submit(comp.a), self.evaluator.submit(comp.b)
        return fa.result(timeout), fb.result(timeout)

    def ready(self) -> bool:
        """True when both evaluations of the current pair are finished."""
        comp = self.comparison()
        return comp is not None and self.evaluator.cached(comp.a) and self.evaluator.cached(comp.b)

    # ---------------------------------------------------------------- answers
    def answer(self, pref: Any, b_labels: tuple[bool, bool] | None = None,
               a_labels: tuple[bool, bool] | None = None, source: str = "person",
               k: int | None = None) -> None:
        """Commit the answer about the current comparison and move to the next.

        ``pref`` is parsed by :func:`~wheelslip.tune.session.parse_preference`; labels are
        ``(feasible, satisfactory)`` and default to :func:`default_labels` of the evaluation;
        ``k``, when given, must be the number of the current comparison (a stale or repeated
        answer is refused). Invalid input raises :class:`~wheelslip.errors.TunerError` and
        stores nothing.
        """
        from wheelslip.tune.session import parse_preference

        t0 = time.perf_counter()
        with self._lock:
            comp = self.session.current()
            if comp is None:
                raise TunerError("answer: the session is complete, no comparison to answer")
            if k is not None and k != comp.k:
                raise TunerError(f"answer: expected an answer to comparison {comp.k}, received "
                                 f"one for comparison {k} (answered already?)")  # fmt: skip
            pref = parse_preference(pref)
            b_labels = _check_labels(b_labels, "b_labels")
            a_labels = _check_labels(a_labels, "a_labels")
            ev_a, ev_b = self.evaluations()
            b_labels = default_labels(ev_b) if b_labels is None else b_labels
            if comp.a_labels is None and a_labels is None:
                a_labels = default_labels(ev_a)
            key = self._key(comp, pref, b_labels, a_labels)
            fut = self._spec.pop(key, None)
            for other in self._spec.values():
                other.cancel()
            self._spec.clear()
            adopted = None
            if fut is not None and not fut.cancelled():
                try:
                    adopted = fut.result()
                except Exception:  # noqa: BLE001 - fall back to computing it here
                    adopted = None
            self.session.answer(pref, b_labels, a_labels, source=source,
                                metrics=(ev_a.stored_metrics(), ev_b.stored_metrics()),
                                advanced=adopted)  # fmt: skip
            self._prepare(t0)

    @staticmethod
    def _key(comp, pref, b_labels, a_labels) -> tuple:
        a = tuple(map(bool, a_labels)) if comp.a_labels is None and a_labels is not None else None
        return (comp.k, int(pref), tuple(map(bool, b_labels)), a)

    def _prepare(self, t_answer: float | None) -> None:
        """Submit the current pair; once both are simulated, start the speculations."""
        comp = self.session.current()
        if comp is None:
            return
        fa = self.evaluator.submit(comp.a)
        fb = self.evaluator.submit(comp.b)

        def _both_done(_: Future) -> None:
            if fa.done() and fb.done():
                self._tasks.put((self._on_pair_ready, (comp, fa, fb, t_answer)))

        fa.add_done_callback(_both_done)
        fb.add_done_callback(_both_done)

    def _on_pair_ready(self, comp, fa: Future, fb: Future, t_answer: float | None) -> None:
        if t_answer is not None:
            with self._wait_lock:
                if comp.k not in self._waited:
                    self._waited.add(comp.k)
                    self.waits.append(time.perf_counter() - t_answer)
        if not self.speculate or comp.k >= self.session.spec.iterations:
            return
        if fa.cancelled() or fb.cancelled() or fa.exception() or fb.exception():
            return
        ev_a, ev_b = fa.result(), fb.result()
        with self._lock:
            now = self.session.current()
            if now is None or now.k != comp.k or self._spec_for == comp.k:
                return
            self._spec_for = comp.k
            b_lab = default_labels(ev_b)
            a_lab = default_labels(ev_a) if comp.a_labels is None else None
            for pref in (-1, 1, 0):
                rows = self.session.pending_rows(pref, b_lab, a_lab)
                opt = copy.deepcopy(self.session.optimizer)
                try:
                    f = self.evaluator.call(_speculate, opt, rows)
                except RuntimeError:  # pool shut down
                    return
                f.add_done_callback(
                    lambda f: self._tasks.put((self._simulate_speculation, (f,)))
                )
                self._spec[self._key(comp, pref, b_lab, a_lab)] = f

    def _simulate_speculation(self, f: Future) -> None:
        if f.cancelled() or f.exception() is not None:
            return
        opt = f.result()
        if not opt.done:
            self.evaluator.submit(opt.ask()[0])

    def _run_tasks(self) -> None:
        while True:
            item = self._tasks.get()
            if item is None:
                return
            fn, args = item
            try:
                fn(*args)
            except RuntimeError:  # pool shut down while closing
                pass
            except Exception:  # noqa: BLE001 - prefetch is best effort; answers redo the work
                pass

    def close(self) -> None:
        """Cancel the speculations and stop the prefetch thread (the evaluator stays open)."""
        with self._lock:
            for f in self._spec.values():
                f.cancel()
            self._spec.clear()
        self._tasks.put(None)
        self._worker.join(timeout=5.0)


def _check_labels(labels: Any, where: str) -> tuple[bool, bool] | None:
    """``(feasible, satisfactory)`` as two bools, or None."""
    if labels is None:
        return None
    if (
        not isinstance(labels, tuple | list)
        or len(labels) != 2
        or not all(isinstance(v, bool | np.bool_) for v in labels)
    ):
        raise TunerError(f"{where}: expected (feasible, satisfactory) as two booleans, received "
                         f"{labels!r}")  # fmt: skip
    return bool(labels[0]), bool(labels[1])


def measure_comparison_wait(comparisons: int = 8, look_s: float = 3.0, *, workers: int = 2,
                            speculate: bool = True, n_initial: int = 4, seed: int = 0,
                            oracle: str = "engineer") -> dict[str, Any]:
    """Wait between two comparisons as a person sees it, on the full tuning manoeuvre.

    A simulated person looks at each pair for ``look_s`` seconds, then answers with the
    ``oracle``'s preference and the proposed labels; the wait is the time from the answer to
    both runs of the next pair being available. Comparison 1 (worker start-up) is not counted.

    Returns
    -------
    dict
        ``waits_s`` (one per comparison after the first), ``max_s``, ``mean_s``, and the
        settings.
    """
    import tempfile
    from pathlib import Path

    from wheelslip.tune.oracle import get_oracle
    from wheelslip.tune.session import TuningSession

    o = get_oracle(oracle)
    waits = []
    with tempfile.TemporaryDirectory() as tmp:
        s = TuningSession.open(Path(tmp) / "wait.sqlite", iterations=comparisons,
                               n_initial=n_initial, seed=seed)  # fmt: skip
        with Evaluator(s.spec.eval_spec, workers=workers) as ev:
            loop = TuningLoop(s, ev, speculate=speculate)
            try:
                while (comp := loop.comparison()) is not None:
                    a, b = loop.evaluations()
                    time.sleep(look_s)
                    t0 = time.perf_counter()
                    loop.answer(o.prefer(a, b), k=comp.k)
                    if loop.comparison() is not None:
                        loop.evaluations()
                        waits.append(time.perf_counter() - t0)
            finally:
                loop.close()
        s.close()
    return {
        "waits_s": [round(w, 4) for w in waits],
        "max_s": max(waits) if waits else None,
        "mean_s": float(np.mean(waits)) if waits else None,
        "comparisons": comparisons, "look_s": look_s, "workers": workers,
        "speculate": speculate, "n_initial": n_initial,
    }  # fmt: skip
