"""Helpers of the tuning-interface tests: small sessions and a synthetic person."""

from __future__ import annotations

import numpy as np
import pytest

from wheelslip.tune.session import TuningSession

#: A short session: 6 comparisons, 3 initial samples, a 1 s manoeuvre (fast runs).
SMALL = dict(iterations=6, n_initial=3, duration=1.0, seed=0)


def synthetic_pref(a: np.ndarray, b: np.ndarray) -> int:
    """A person who likes P near 300, Q near 700 and N near 500 (scaled distances)."""
    target = np.array([300.0, 700.0, 500.0])
    scale = np.array([1000.0, 1000.0, 2000.0])
    da = np.sum(((np.asarray(a) - target) / scale) ** 2)
    db = np.sum(((np.asarray(b) - target) / scale) ** 2)
    return 0 if abs(da - db) < 1e-3 else (-1 if db < da else 1)


def synthetic_labels(x: np.ndarray) -> tuple[bool, bool]:
    """Unstable when P is small and N large (an invented constraint)."""
    ok = not (x[0] < 150 and x[2] > 1500)
    return ok, ok


def answer_synthetically(s: TuningSession, n: int | None = None) -> list:
    """Answer up to ``n`` comparisons (all when None); returns the comparisons answered."""
    shown = []
    while (c := s.current()) is not None and (n is None or len(shown) < n):
        shown.append(c)
        s.answer(synthetic_pref(c.a, c.b), synthetic_labels(c.b),
                 synthetic_labels(c.a) if c.a_labels is None else None)
    return shown


@pytest.fixture
def new_session(tmp_path):
    """Factory: a fresh small session in tmp_path (closed at the end)."""
    opened = []

    def make(name: str = "s.sqlite", **kw):
        s = TuningSession.open(tmp_path / name, **{**SMALL, **kw})
        opened.append(s)
        return s

    yield make
    for s in opened:
        try:
            s.close()
        except Exception:  # noqa: BLE001 - already closed
            pass
