"""The per-seed table of docs/tuning.md ("A person's time halved") from time_halved.py's files.

Usage::

    python benchmarks/time_halved_table.py docs/data/time_halved_candidates_3.json \
        [docs/data/time_halved_two_answers.json ...]

The first file's variant gives the columns "reaches it at" and "score after its questions";
every further file adds a "reaches it at" column. Runs that never reach the target count as
51 in the medians (beyond either budget), as time_halved.py does.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def _reach(v: int | None) -> str:
    return "not in budget" if v is None else str(v)


def _watched(q: int | None, runs: int) -> str:
    """Runs shown up to question ``q`` (``runs`` per question) and how many of them were new."""
    return "-" if q is None else f"{runs * q} ({(runs - 1) * q + 1})"


def table(paths: list[Path]) -> str:
    """Markdown table: seed, target, default reach, each variant's reach, first's final."""
    runs = [json.loads(p.read_text()) for p in paths]
    heads = ["seed", "target score", "today (2 runs, 13 initial) reaches it at"]
    heads += [f"{p.stem} reaches it at" for p in paths]
    heads.append(f"{paths[0].stem}: score after {runs[0]['seeds'][0]['variant_questions']}")
    k = 3 if runs[0]["variant"].get("candidates") == 3 else 2
    heads += ["runs shown (new) until reached: today", f"{paths[0].stem}"]
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for i, row in enumerate(runs[0]["seeds"]):
        cells = [str(row["seed"]), f"{row['target']:.4f}", _reach(row["default_reaches"])]
        cells += [_reach(r["seeds"][i]["variant_reaches"]) for r in runs]
        cells.append(f"{row['variant_final']:.4f}")
        cells += [_watched(row["default_reaches"], 2), _watched(row["variant_reaches"], k)]
        lines.append("| " + " | ".join(cells) + " |")
    med = ["median", "", f"{np.median([s['default_reaches'] or 51 for s in runs[0]['seeds']]):g}"]
    med += [f"{np.median([s['variant_reaches'] or 51 for s in r['seeds']]):g}" for r in runs]
    med += ["", "", ""]
    lines.append("| " + " | ".join(med) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(table([Path(p) for p in sys.argv[1:]]))
