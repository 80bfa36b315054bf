"""Figures for files: a matplotlib Figure on the Agg canvas (no pyplot), and several figures drawn
at once on the machine's cores.

Why not pyplot: importing it costs ~0.3 s (backend resolution, the figure manager), and its
registry keeps every figure alive until closed; a file needs neither. Why in parallel: drawing a
figure is ~0.1-0.3 s of Python (tick and text layout) that one core cannot speed up, and a run
writes seven of them.
"""

from __future__ import annotations

import gc
import os
import sys
import threading
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Resolution of every PNG the package writes (dots per inch).
DPI = 110


def new_figure(figsize: tuple[float, float]) -> Figure:
    """An empty Figure of ``figsize`` (inches) at :data:`DPI`, drawn by the Agg canvas.

    Created at the resolution it is saved at, so that a layout pass (``tight_layout``) and the
    final drawing measure text with the same renderer (and its cache) instead of two."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # (matplotlib only when drawing)
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=DPI)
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


def run_parallel(jobs: Sequence[Callable[[], Any]], min_jobs: int = 3) -> list[Any]:
    """Call every job (e.g. draw and save one figure) and return their results in order: in
    forked worker processes, one per core, when there are at least ``min_jobs`` of them, the
    machine has more than one core, the platform forks (Linux) and this process runs no other
    thread (a fork beside a running thread can inherit a held lock); in this process otherwise.
    A job's exception is raised here."""
    workers = min(len(jobs), _cores())
    if (len(jobs) < min_jobs or workers < 2 or not sys.platform.startswith("linux")
            or threading.active_count() > 1):
        return [job() for job in jobs]
    return _run_forked(jobs, workers)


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
