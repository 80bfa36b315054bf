"""The wait between two comparisons as a person sees it (used by ``test_tune_wait.py`` and by
hand: ``python benchmarks/tune_wait.py``)."""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from wheelslip.tune.loop import TuningLoop
from wheelslip.tune.oracle import get_oracle
from wheelslip.tune.pool import Evaluator
from wheelslip.tune.session import TuningSession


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
    o = get_oracle(oracle)
    waits = []
    with tempfile.TemporaryDirectory() as tmp:
        s = TuningSession.open(Path(tmp) / "wait.sqlite", iterations=comparisons,
                               n_initial=n_initial, seed=seed)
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
    }


if __name__ == "__main__":
    print(json.dumps(measure_comparison_wait(), indent=2))
