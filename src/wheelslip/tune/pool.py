"""Candidates simulated in a pool of worker processes (the closed loop is a Python loop, so
threads would not run in parallel), results cached by parameter values."""

from __future__ import annotations

import multiprocessing
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

from wheelslip.errors import TunerError
from wheelslip.tune.defaults import DEFAULT_UPPER
from wheelslip.tune.evaluate import EvalSpec, Evaluation, evaluate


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
                                         spec.config_path, backend=spec.backend))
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

    def __init__(self, spec: EvalSpec = EvalSpec(), workers: int = 0) -> None:  # noqa: B008 (frozen)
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
            )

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
