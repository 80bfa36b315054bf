"""Wait between two tuning comparisons (answer -> next pair simulated), full tuning manoeuvre.

Run with ``pytest benchmarks/test_tune_wait.py -m slow -s``; the issue asks for under 2 s on a
2-core machine. Prints and records (``extra_info``) every wait; it asserts nothing about time.
"""

from __future__ import annotations

import pytest
from tune_wait import measure_comparison_wait


@pytest.mark.slow
@pytest.mark.parametrize("speculate", [True, False], ids=["prefetch", "no-prefetch"])
def test_wait_between_comparisons(benchmark, speculate):
    result = benchmark.pedantic(
        measure_comparison_wait, kwargs=dict(comparisons=8, look_s=3.0, workers=2,
                                             speculate=speculate),
        rounds=1, iterations=1,
    )
    benchmark.extra_info.update(result)
    print(f"\nprefetch={speculate}: max {result['max_s']:.3f} s, mean {result['mean_s']:.3f} s, "
          f"waits {result['waits_s']}")
    assert len(result["waits_s"]) == 7
