"""C-GLISp on Mishra's bird and the camel six-humps (with their constraints), 10 seeds, 50
evaluations, 13 initial samples: pairwise questions (today) and three-run questions answered
with the best of three (``candidates=3``: 24 questions of two samples plus one pairwise). The
comparator knows only the objective and the two labels (``benchmarks.compare``). Usage::

    python benchmarks/cglisp_three_runs.py --out docs/data/cglisp_three_runs.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from wheelslip.tune.benchmarks import format_benchmark, run_benchmark


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("cglisp_three_runs.json"))
    ap.add_argument("--candidates", type=int, action="append", default=None)
    a = ap.parse_args()
    out = {}
    for problem in ("mishra_bird", "camel_six_humps"):
        for candidates in a.candidates or (2, 3):
            r = run_benchmark(problem, seeds=range(10), max_evals=50, n_initial=13,
                              candidates=candidates)
            print(f"candidates={candidates}\n" + format_benchmark(r), flush=True)
            out[f"{problem}/candidates={candidates}"] = r
            a.out.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
