"""Figures for files: a matplotlib Figure on the Agg canvas (no pyplot), and several figures drawn
at once on the machine's cores.

Why not pyplot: importing it costs ~0.3 s (backend resolution, the figure manager), and its
registry keeps every figure alive until closed; a file needs neither. Why in parallel: drawing a
figure is ~0.1-0.3 s of Python (tick and text layout) that one core cannot speed up, and a run
writes seven of them. Why a :class:`Painter` forked ahead: importing matplotlib itself takes
0.3-0.5 s, which a command can spend on another core while it computes what it will draw.
"""

from __future__ import annotations

import gc
import importlib
import os
import pickle
import signal
import struct
import sys
import tempfile
import threading
import traceback
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Resolution of every PNG the package writes (dots per inch).
DPI = 110


def new_figure(figsize: tuple[float, float], dpi: float = DPI) -> Figure:
    """An empty Figure of ``figsize`` (inches) at ``dpi`` (default :data:`DPI`), drawn by the
    Agg canvas.

    Created at the resolution it is saved at, so that a layout pass (``tight_layout``) and the
    final drawing measure text with the same renderer (and its cache) instead of two."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # (matplotlib only when drawing)
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def tight_layout(fig: Figure) -> None:
    """``fig.tight_layout()``, leaving no layout engine behind: the placeholder engine that
    ``tight_layout`` sets makes every ``savefig`` draw the whole figure once more before drawing
    it (a third of the time of a save)."""
    fig.tight_layout()
    fig.set_layout_engine(None)


#: The jobs of the running :func:`run_parallel` (forked workers inherit them; no pickling).
_JOBS: Sequence[Callable[[], Any]] = ()


def _run_job(i: int) -> Any:
    return _JOBS[i]()


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _can_fork() -> bool:
    """The platform forks (Linux) and this process runs no other thread (a fork beside a
    running thread can inherit a held lock)."""
    return sys.platform.startswith("linux") and threading.active_count() == 1


def run_parallel(jobs: Sequence[Callable[[], Any]], min_jobs: int = 3) -> list[Any]:
    """Call every job (e.g. draw and save one figure) and return their results in order: in
    forked worker processes, one per core, when there are at least ``min_jobs`` of them, the
    machine has more than one core and :func:`_can_fork`; in this process otherwise. A job's
    exception is raised here."""
    workers = min(len(jobs), _cores())
    if len(jobs) < min_jobs or workers < 2 or not _can_fork():
        return [job() for job in jobs]
    return _run_forked(jobs, workers)


def _import_matplotlib() -> None:
    """What drawing on the Agg canvas imports (:func:`new_figure`, ``savefig``)."""
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401


class Painter:
    """A process forked at once that imports matplotlib while this one computes what it will
    draw, then runs the figure jobs it is handed (:meth:`submit`, with :func:`run_parallel`: on
    all cores) while this one goes on (:meth:`collect` waits for them).

    The jobs must pickle (module-level functions and their data) and need nothing the fork did
    not inherit or cannot import cheaply: what a job computes with numba would compile or load
    its machine code again in the painter. Where :func:`run_parallel` would not fork (one core,
    not Linux, a running thread), nothing is forked and :meth:`collect` runs the jobs here.
    Use it as a context manager: leaving the block unsubmitted ends the process, leaving it
    submitted waits for it (an error or Ctrl-C of this process leaves no process behind).
    ``min_jobs``: as :func:`run_parallel`'s (``reproduce`` hands it its two tunings with 2).
    ``preload``: modules the painter imports beside matplotlib before the jobs come, which the
    processes it forks for them inherit (``reproduce``'s tunings: scipy.stats alone 0.66 s)."""

    def __init__(self, min_jobs: int = 3, preload: Sequence[str] = ()) -> None:
        self._min_jobs = min_jobs  #: as run_parallel's: fewer jobs run one after the other
        self._preload = tuple(preload)
        self._pid: int | None = None
        self._jobs: Sequence[Callable[[], Any]] | None = None
        if _cores() < 2 or not _can_fork():
            return
        sys.stdout.flush()
        sys.stderr.flush()
        # the jobs go through an unnamed file (any size, no blocking); the pipe says when
        self._file = tempfile.TemporaryFile()
        go_r, self._go = os.pipe()
        self._done, done_w = os.pipe()
        try:
            pid = os.fork()
        except OSError:  # (a process limit): the jobs run here
            for fd in (go_r, self._go, self._done, done_w):
                os.close(fd)
            self._file.close()
            return
        if pid == 0:  # the painter
            code = 1
            try:
                os.close(self._go)
                os.close(self._done)
                code = self._serve(go_r, done_w)
            finally:
                os._exit(code)
        os.close(go_r)
        os.close(done_w)
        self._pid = pid

    def _serve(self, go: int, done: int) -> int:
        """The painter's life: import, wait for the jobs, run them, send back the outcome."""
        text = ""
        try:
            _import_matplotlib()
            for module in self._preload:
                importlib.import_module(module)
            head = _read_all(go)
            if len(head) != 8:  # closed unsubmitted: nothing to draw
                return 0
            (size,) = struct.unpack("<Q", head)
            fd = self._file.fileno()
            data = b"".join(_pread_all(fd, size))
            outcome: tuple[str, Any] = ("ok", run_parallel(pickle.loads(data), self._min_jobs))
        except BaseException as err:  # noqa: BLE001 - every failure goes back to the caller
            outcome = ("error", err)
            text = "".join(traceback.format_exception(err))
        try:
            blob = pickle.dumps(outcome)
        except Exception:  # an exception that does not pickle: its traceback as text
            blob = pickle.dumps(("error", RuntimeError(text)))
        _write_all(done, blob)
        return 0

    def submit(self, jobs: Sequence[Callable[[], Any]]) -> None:
        """Hand the painter ``jobs`` (once); it runs them while this process goes on."""
        if self._jobs is not None:
            raise RuntimeError("a Painter takes one list of jobs")
        self._jobs = jobs
        if self._pid is None:
            return
        data = pickle.dumps(list(jobs), protocol=pickle.HIGHEST_PROTOCOL)
        self._file.write(data)
        self._file.flush()
        try:
            _write_all(self._go, struct.pack("<Q", len(data)))
        except BrokenPipeError:  # the painter died: collect() says so
            pass
        os.close(self._go)
        self._go = -1

    def collect(self) -> list[Any]:
        """The results of the submitted jobs in order (a job's exception is raised here)."""
        if self._jobs is None:
            raise RuntimeError("nothing submitted")
        if self._pid is None:
            return run_parallel(self._jobs, self._min_jobs)
        blob = _read_all(self._done)
        self._end()
        if not blob:
            raise RuntimeError("the figure process ended without an answer")
        kind, value = pickle.loads(blob)
        if kind == "error":
            raise value
        return value

    def _end(self) -> None:
        """Close this side and reap the painter: unsubmitted, it is ended (it runs no job and
        has forked nothing); submitted, it has answered."""
        if self._pid is None:
            return
        for fd in (self._go, self._done):
            if fd >= 0:
                os.close(fd)
        self._go = self._done = -1
        if self._jobs is None:
            os.kill(self._pid, signal.SIGKILL)
        os.waitpid(self._pid, 0)
        self._pid = None
        self._file.close()

    def __enter__(self) -> Painter:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pid is not None and self._jobs is not None and self._done >= 0:
            _read_all(self._done)  # submitted: let the figures finish, then reap
        self._end()


def _read_all(fd: int) -> bytes:
    """Everything from ``fd`` until end of file."""
    parts = []
    while chunk := os.read(fd, 1 << 16):
        parts.append(chunk)
    return b"".join(parts)


def _pread_all(fd: int, size: int) -> list[bytes]:
    """``size`` bytes of file ``fd`` from its start."""
    parts, got = [], 0
    while got < size:
        chunk = os.pread(fd, size - got, got)
        if not chunk:
            raise EOFError("short job file")
        parts.append(chunk)
        got += len(chunk)
    return parts


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def _run_forked(jobs: Sequence[Callable[[], Any]], workers: int) -> list[Any]:
    """:func:`run_parallel`'s forked pool of ``workers`` processes."""
    global _JOBS
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    sys.stdout.flush()
    sys.stderr.flush()
    _JOBS = jobs
    # the inherited objects out of the collector's reach: a collection in a worker would write
    # to every one of them and so copy the parent's whole heap, page by page
    gc.freeze()
    try:
        ctx = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
            return list(pool.map(_run_job, range(len(jobs))))
    finally:
        gc.unfreeze()
        _JOBS = ()
