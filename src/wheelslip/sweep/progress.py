"""Progress display of a sweep: runs done, failures and estimated time left.

On a terminal a rich progress bar; otherwise (logs, CI) one plain line on stderr at most every
``every`` seconds and at the end.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

from .execute import Progress


def _eta(done: int, done0: int, total: int, t0: float) -> str:
    ran = done - done0
    if ran <= 0:
        return "?"
    left = (time.perf_counter() - t0) / ran * (total - done)
    return f"{left:.0f} s" if left < 120 else f"{left / 60:.1f} min"


@contextmanager
def sweep_progress(label: str = "sweep", every: float = 10.0) -> Iterator[Progress]:
    """A ``(done, total, failures)`` callback for :func:`~wheelslip.sweep.run_sweep`."""
    t0, last = time.perf_counter(), 0.0
    done0: int | None = None  # runs done when the first report came (resumed sweeps)
    if sys.stderr.isatty():
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        bar = Progress(
            TextColumn(label), BarColumn(), MofNCompleteColumn(), TextColumn("runs,"),
            TextColumn("[red]{task.fields[failures]} failed"), TimeElapsedColumn(),
            TextColumn("ETA"), TimeRemainingColumn(), console=Console(stderr=True),
        )
        with bar:
            task = bar.add_task(label, total=None, failures=0)

            def cb(done: int, total: int, failures: int) -> None:
                bar.update(task, completed=done, total=total, failures=failures)

            yield cb
        return

    def plain(done: int, total: int, failures: int) -> None:
        nonlocal t0, last, done0
        if done0 is None:
            done0 = done
            t0 = time.perf_counter()
        now = time.perf_counter()
        if done == total or now - last >= every:
            last = now
            eta = _eta(done, done0, total, t0)
            print(f"{label}: {done}/{total} runs, {failures} failed, ETA {eta}",
                  file=sys.stderr, flush=True)

    yield plain
