"""Run a sweep on an executor: a local process pool, a Dask cluster, or any
``concurrent.futures.Executor``.

The parent process plans every run first (so a bad value is refused before anything runs), skips
the keys already in the store, keeps a bounded number of runs in flight, and stores each result as
soon as its future completes; a killed sweep therefore loses at most the runs in flight, and the
next invocation runs exactly the missing keys.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import logging
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import SweepError
from .runs import Run, execute_run, plan_runs
from .spec import SweepSpec
from .store import RunStore

#: How long to try to reach a Dask scheduler.
CONNECT_TIMEOUT = "10s"
#: Store file inside the output directory.
STORE_NAME = "runs.sqlite"

Progress = Callable[[int, int, int], None]  # (runs done incl. skipped, total, failures)


@dataclass(frozen=True)
class SweepStats:
    """What one invocation of :func:`run_sweep` did."""

    total: int  #: runs in the sweep
    skipped: int  #: already stored when it started
    executed: int  #: run and stored by this invocation
    failed: int  #: of those, failed or diverged
    elapsed_s: float
    store: Path


#: How often (s) a worker checks that the sweep that started it is still alive.
ORPHAN_POLL_S = 0.5


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP reached the sweep: it stops like on Ctrl-C (workers ended, stored runs
    kept). ``signum`` is the signal's number."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


@contextmanager
def stop_on_signals() -> Iterator[None]:
    """Within the block SIGTERM and SIGHUP raise :class:`Terminated` in the main thread, so the
    executor is shut down and its workers ended (``kill PID`` leaves nothing behind)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):  # noqa: ARG001
        raise Terminated(signum)

    sigs = [signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])
    saved = {s: signal.signal(s, handler) for s in sigs}
    try:
        yield
    finally:
        for s, h in saved.items():
            signal.signal(s, h)


def exit_with_parent(parent_pid: int) -> None:
    """In a worker: end this process when ``parent_pid`` (the sweep) dies, by the kernel's
    parent-death signal on Linux and by a watchdog thread everywhere (a re-parented worker)."""
    import signal
    import threading

    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass
    if os.getppid() != parent_pid:  # died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(ORPHAN_POLL_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="wheelslip-orphan-watch", daemon=True).start()


def _warm_worker(parent_pid: int | None = None) -> None:
    """Process-pool initializer: die quietly on SIGTERM/SIGHUP (a forked worker inherits the
    sweep's :func:`stop_on_signals` handler, which would print a traceback when the sweep ends
    its workers during this warm-up), exit with the parent, import the simulator and load its
    compiled kernels once."""
    import signal

    for s in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if s is not None:
            signal.signal(s, signal.SIG_DFL)
    if parent_pid is not None:
        exit_with_parent(parent_pid)
    from ..sim.runner import simulate

    simulate("paper-tuning-manoeuvre", controller="none", duration=0.02)


def _end_workers(ex: cf.ProcessPoolExecutor) -> None:
    """Terminate the pool's worker processes (after an interruption: runs in flight are lost)."""
    for proc in list((getattr(ex, "_processes", None) or {}).values()):
        if proc.is_alive():
            proc.terminate()


@contextmanager
def _quiet_pool_manager() -> Iterator[None]:
    """Within the block an exception of a process pool's manager thread prints nothing: it may
    be reading a result from a worker the moment :func:`_end_workers` ends it, and then dies
    with a traceback on stderr (seen once under load after SIGHUP), while the sweep is stopping
    because it was told to."""
    import threading

    default = threading.excepthook

    def quiet(args) -> None:
        if type(args.thread).__name__ != "_ExecutorManagerThread":
            default(args)

    threading.excepthook = quiet
    try:
        yield
    finally:
        threading.excepthook = default


def local_workers(workers: int | None) -> int:
    """``workers`` or the number of cores this process may use."""
    if workers is not None:
        if workers < 1:
            raise SweepError(f"--workers: expected a positive number, got {workers}")
        return workers
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


@contextmanager
def open_executor(workers: int | None = None, scheduler: str | None = None
                  ) -> Iterator[tuple[cf.Executor, int]]:
    """``(executor, n_workers)``: a process pool, or a Dask ``Client.get_executor()``.

    ``scheduler`` is a Dask scheduler address (``tcp://host:8786``) or ``local`` for a
    ``LocalCluster`` of ``workers`` single-threaded worker processes on this machine.
    """
    if scheduler is None:
        n = local_workers(workers)
        ex = cf.ProcessPoolExecutor(max_workers=n, initializer=_warm_worker,
                                    initargs=(os.getpid(),))
        try:
            yield ex, n
        except BaseException:
            with _quiet_pool_manager():
                _end_workers(ex)
                ex.shutdown(wait=True, cancel_futures=True)
            raise
        else:
            ex.shutdown(wait=True, cancel_futures=True)
        return
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise SweepError(
            "--scheduler needs dask.distributed: pip install 'wheelslip[sweep]'"
        ) from None
    cluster = None
    try:
        if scheduler == "local":
            cluster = LocalCluster(
                n_workers=local_workers(workers), threads_per_worker=1,
                dashboard_address=None, silence_logs=logging.WARNING,
            )
            client = Client(cluster)
        else:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as err:
        if cluster is not None:
            cluster.close()
        raise SweepError(f"--scheduler: cannot reach a Dask scheduler at {scheduler!r}: {err}"
                         ) from None
    try:
        n = sum(client.nthreads().values())
        if n < 1:
            raise SweepError(f"--scheduler {scheduler}: the cluster has no workers")
        yield client.get_executor(), n
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _executor_error_row(run: Run, err: BaseException) -> dict[str, Any]:
    return {"key": run.key, "status": "failed", "error": f"executor: {type(err).__name__}: {err}",
            "metrics": {}, "elapsed_s": None}


def execute(runs: list[Run], executor: cf.Executor, n_workers: int, store: RunStore,
            progress: Progress | None = None, done0: int = 0, total: int | None = None,
            backend: str | None = None) -> tuple[int, int]:
    """Run ``runs`` on ``executor`` (simulation ``backend``, None: the compiled loop where it can
    run: each worker process loads a C library once per controller structure and sets each
    run's parameters) with at most ``2 n_workers + 2`` in flight; store each row as its future
    completes. Returns ``(executed, failed)``.

    A run that raises inside the worker is already a row (see
    :func:`~wheelslip.sweep.runs.execute_run`); an error of the executor itself for one task
    (e.g. a Dask worker killed by it) is recorded as a failure of that run. A broken process
    pool stops the sweep with :class:`~wheelslip.errors.SweepError` after storing what finished.
    """
    total = len(runs) + done0 if total is None else total
    pending: dict[cf.Future, Run] = {}
    todo = iter(runs)
    executed = failed = 0
    limit = 2 * n_workers + 2
    task = execute_run if backend is None else functools.partial(execute_run, backend=backend)
    broken: BaseException | None = None
    if progress is not None:
        progress(done0, total, 0)
    try:
        while True:
            while broken is None and len(pending) < limit:
                run = next(todo, None)
                if run is None:
                    break
                try:
                    pending[executor.submit(task, run)] = run
                except cf.BrokenExecutor as err:
                    broken = err
            if not pending:
                break
            finished, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                run = pending.pop(fut)
                try:
                    row = fut.result()
                except cf.BrokenExecutor as err:
                    broken = err
                    continue
                except Exception as err:  # noqa: BLE001 - recorded, the sweep goes on
                    row = _executor_error_row(run, err)
                store.add(run, row)
                executed += 1
                failed += row["status"] != "ok"
                if progress is not None:
                    progress(done0 + executed, total, failed)
    finally:
        for fut in pending:
            fut.cancel()
    if broken is not None:
        raise SweepError(f"the worker pool broke ({type(broken).__name__}: {broken}); "
                         f"{executed} runs stored, run the sweep again to resume")
    return executed, failed


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    executor: cf.Executor | None = None,
    progress: Progress | None = None,
    retry_failed: bool = False,
    backend: str | None = None,
) -> SweepStats:
    """Run every run of ``spec`` not yet stored in ``out/runs.sqlite``.

    Parameters
    ----------
    spec : the validated sweep (:func:`~wheelslip.sweep.spec.load_sweep`).
    out : output directory (created).
    workers : local worker processes (default: all cores), or LocalCluster workers.
    scheduler : Dask scheduler address, or ``local`` for a LocalCluster; default a process pool.
    executor : use this ``concurrent.futures.Executor`` instead (its size is taken as
        ``workers`` or 1).
    progress : called with ``(runs done, total, failures)`` after each run.
    retry_failed : run again the stored runs that failed or diverged.
    backend : simulation backend of the runs (:func:`wheelslip.sim.runner.simulate`).
    """
    t0 = time.perf_counter()
    runs = plan_runs(spec)  # validates every run before anything runs
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with RunStore(out / STORE_NAME) as store:
        if retry_failed:
            planned = {r.key for r in runs}
            store.delete([r["key"] for r in store.rows(planned) if r["status"] != "ok"])
        done = store.keys()
        todo = [r for r in runs if r.key not in done]
        skipped = len(runs) - len(todo)
        executed = failed = 0
        if todo:
            if executor is not None:
                executed, failed = execute(todo, executor, workers or 1, store, progress,
                                           skipped, len(runs), backend)
            else:
                with open_executor(workers, scheduler) as (ex, n):
                    executed, failed = execute(todo, ex, n, store, progress, skipped, len(runs),
                                               backend)
        elif progress is not None:
            progress(len(runs), len(runs), 0)
    return SweepStats(len(runs), skipped, executed, failed, time.perf_counter() - t0,
                      out / STORE_NAME)


def find_run(spec: SweepSpec, key: str) -> Run:
    """The planned run with ``key`` (a unique prefix is enough)."""
    hits = [r for r in plan_runs(spec) if r.key.startswith(key)]
    if len(hits) != 1:
        what = "no run" if not hits else f"{len(hits)} runs"
        raise SweepError(f"--rerun: expected the key of one run of {spec.source}, "
                         f"got {key!r} ({what} match)")
    return hits[0]


def rerun(spec: SweepSpec, out: str | Path, key: str, plots: bool = True) -> tuple[Path, str]:
    """Re-simulate the run ``key`` of ``spec`` (faults included) into ``out/rerun/<key>/``:
    ``result.csv``, ``metrics.json``, ``config.toml`` and PNG plots. Returns (directory, summary).
    """
    from ..save import save_run
    from ..sim.metrics import summary_line
    from .runs import simulate_run, write_run_config

    run = find_run(spec, key)
    d = Path(out) / "rerun" / run.key
    d.mkdir(parents=True, exist_ok=True)
    write_run_config(run, d / "config.toml")
    res = simulate_run(run)
    metrics = save_run(res, run.config, d, plots=plots)
    return d, summary_line(res, metrics)
