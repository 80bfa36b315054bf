"""Compare two ``wheelslip reproduce`` summary.json files (a refactor must change no result):
``python benchmarks/compare_summary.py BEFORE/summary.json AFTER/summary.json``; exit 0 when
they are equal except the wall-clock ``seconds`` keys, else print the differing paths."""

from __future__ import annotations

import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

#: Keys whose values are wall-clock timings, not results.
IGNORE = {"seconds"}


def differences(x: Any, y: Any, path: str = "") -> Iterator[tuple[str, Any, Any]]:
    """(path, before, after) of every leaf that differs (types, keys, lengths, values)."""
    if type(x) is not type(y):
        yield path, x, y
    elif isinstance(x, dict):
        for k in sorted(set(x) | set(y)):
            if k in IGNORE:
                continue
            if k not in x or k not in y:
                yield f"{path}/{k}", x.get(k, "<missing>"), y.get(k, "<missing>")
            else:
                yield from differences(x[k], y[k], f"{path}/{k}")
    elif isinstance(x, list):
        if len(x) != len(y):
            yield path, f"length {len(x)}", f"length {len(y)}"
        for i, (u, v) in enumerate(zip(x, y, strict=False)):
            yield from differences(u, v, f"{path}[{i}]")
    elif x != y:
        yield path, x, y


def main(before: str, after: str) -> int:
    diffs = list(differences(json.loads(Path(before).read_text()),
                             json.loads(Path(after).read_text())))
    print("IDENTICAL (wall-clock 'seconds' ignored)" if not diffs else f"{len(diffs)} differences")
    for d in diffs[:40]:
        print(*d)
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
