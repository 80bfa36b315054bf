"""The files of one run: ``result.csv`` (round-trip floats), ``metrics.json`` and the overview
plots, written the same way by ``wheelslip simulate`` and a sweep's ``--rerun``."""

from __future__ import annotations

import json
from functools import partial
from pathlib import Path
from typing import Any

from .canvas import Painter, run_parallel
from .setup.config import Config
from .sim.metrics import compute_metrics
from .sim.result import SimResult


def save_run(res: SimResult, cfg: Config, out: str | Path, *, plots: bool = True,
             painter: Painter | None = None) -> dict[str, Any]:
    """Write ``result.csv``, ``metrics.json`` and (``plots``) the overview PNGs of ``res``, run
    with configuration ``cfg``, into the directory ``out`` (created if missing); returns the
    metrics. ``painter``: a :class:`wheelslip.canvas.Painter` forked before the run, which
    draws the figures while this process writes the CSV.

    >>> import tempfile, wheelslip as ws
    >>> res = ws.simulate("paper-braking-mu-drop", duration=0.05)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     m = save_run(res, ws.load_config(), d, plots=False)
    ...     sorted(p.name for p in Path(d).iterdir())
    ['metrics.json', 'result.csv']
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    metrics = compute_metrics(res, cfg)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, sort_keys=True) + "\n")
    jobs = [partial(res.to_csv, out / "result.csv")]
    if plots:
        from .plots import overview_jobs

        figures = overview_jobs(res, out, lost_control_t=metrics.get("lost_control_t"),
                                tire=cfg.make_tire())
        if painter is not None:
            painter.submit(figures)
            res.to_csv(out / "result.csv")
            painter.collect()
            return metrics
        jobs += figures
    run_parallel(jobs)  # the CSV beside the figures, on all cores
    return metrics
