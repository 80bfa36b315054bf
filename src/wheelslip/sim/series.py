"""Helpers over recorded time series shared by the metric modules."""

from __future__ import annotations

import numpy as np

from ..slip import iso_to_driving
from .result import SimResult

REAR = ("RL", "RR")


def paper_kappa(res: SimResult, wheel: str) -> np.ndarray:
    """True slip of ``wheel`` in the paper's signed definitions (from the ISO channel)."""
    k = res[f"kappa_{wheel}"]
    return np.where(k > 0, iso_to_driving(np.maximum(k, 0.0)), k)


def segments(mask: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [start, stop) where ``mask`` is true."""
    m = np.concatenate(([False], mask.astype(bool), [False]))
    d = np.diff(m.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))
