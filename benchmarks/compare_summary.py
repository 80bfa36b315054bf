"""Compare two ``wheelslip reproduce`` summary.json files (a refactor must change no result):
``python benchmarks/compare_summary.py BEFORE/summary.json AFTER/summary.json``; exit 0 when
equal except the wall-clock ``seconds`` keys, else the differing paths (first 40)."""

import json
import sys

a = json.load(open(sys.argv[1])); b = json.load(open(sys.argv[2]))
def walk(x, y, path=""):
    if type(x) != type(y):
        yield path, x, y; return
    if isinstance(x, dict):
        for k in sorted(set(x) | set(y)):
            if k not in x or k not in y:
                yield f"{path}/{k}", x.get(k, "<missing>"), y.get(k, "<missing>")
            else:
                yield from walk(x[k], y[k], f"{path}/{k}")
    elif isinstance(x, list):
        if len(x) != len(y):
            yield path, f"len {len(x)}", f"len {len(y)}"
        for i, (u, v) in enumerate(zip(x, y)):
            yield from walk(u, v, f"{path}[{i}]")
    elif x != y:
        yield path, x, y
IGNORE = {"seconds"}  # wall-clock timings
diffs = [d for d in walk(a, b) if d[0].rsplit("/", 1)[-1] not in IGNORE]
raw_same = not diffs

print("IDENTICAL (wall-clock 'seconds' ignored)" if raw_same else f"{len(diffs)} differences")
for d in diffs[:40]:
    print(*d)
sys.exit(0 if raw_same else 1)
