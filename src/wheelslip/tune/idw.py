"""Inverse-distance-weighting terms of C-GLISp: exploration function and label interpolants.

All functions take ``d2``, the (K, N) squared distances from K query points to the N samples in
scaled units. A query that coincides with a sample (``d2 < TOL``) takes that sample's value.
"""

from __future__ import annotations

import numpy as np

TOL = 1e-12  #: squared distance under which a query point coincides with a sample


def exploration(
    d2: np.ndarray, *, scale: bool = False, progress: float = 0.0, best_density: float = 0.0
) -> np.ndarray:
    """IDW exploration term ``z(x)``, 0 at samples, growing with the distance from all samples.

    Without scaling ``z = atan(1 / sum_i 1/d_i^2)`` (GLISp). With ``scale`` (C-GLISp, used for
    budgets above 30 samples) ``z = (1 - p) atan(w_best / sum_i 1/d_i^2) + p atan(1 / sum_i
    1/d_i^2)``, with ``p = progress`` = samples so far / budget and ``w_best = sum_{j != best}
    1/d(x_best, x_j)^2`` (``best_density``), which makes early exploration relative to how densely
    the best sample is surrounded.
    """
    mask = d2 < TOL
    return exploration_masked(mask, np.where(mask, 1.0, d2), scale=scale, progress=progress,
                              best_density=best_density)


def exploration_masked(
    mask: np.ndarray, safe: np.ndarray, *, scale: bool = False, progress: float = 0.0,
    best_density: float = 0.0,
) -> np.ndarray:
    """:func:`exploration` from ``mask = d2 < TOL`` and ``safe = where(mask, 1, d2)``."""
    inv = 1.0 / safe
    aux = 1.0 / inv.sum(axis=1)
    if scale:
        z = (1.0 - progress) * np.arctan(aux * best_density) + progress * np.arctan(aux)
    else:
        z = np.arctan(aux)
    return np.where(mask.any(axis=1), 0.0, z) if mask.any() else z


def idw_weights(d2: np.ndarray) -> np.ndarray:
    """IDW weights ``exp(-d^2) / d^2`` (squared distances ``d2``; samples hit are masked)."""
    safe = np.where(d2 < TOL, 1.0, d2)
    return np.exp(-safe) / safe


def interpolate_labels(d2: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """IDW interpolant of 0/1 labels (feasible, satisfactory): a value in [0, 1]."""
    return LabelWeights(d2).interpolate(labels)


class LabelWeights:
    """The parts of the IDW label interpolant that do not depend on the labels.

    Built once from ``d2`` (and, optionally, the mask ``d2 < TOL`` and the masked distances when
    the caller has them), it interpolates several label vectors at the same query points with
    the arithmetic of :func:`interpolate_labels`.
    """

    __slots__ = ("hit", "idx", "w", "positive", "denominator", "nearest_idx")

    def __init__(self, d2: np.ndarray, mask: np.ndarray | None = None,
                 safe: np.ndarray | None = None) -> None:
        if mask is None:
            mask = d2 < TOL
        # rows that coincide with a sample, and that sample (None: no row does)
        self.hit: np.ndarray | None = None
        self.idx: np.ndarray | None = None
        if mask.any():
            self.hit, self.idx = np.asarray(mask.any(axis=1)), mask.argmax(axis=1)
        if safe is None:
            safe = np.where(mask, 1.0, d2)
        self.w = np.exp(-safe) / safe  # idw_weights(d2)
        sw = self.w.sum(axis=1)
        positive = sw > 0.0
        # rows with a positive weight sum (None: all of them, the usual case), the nearest sample
        self.positive: np.ndarray | None = None
        self.nearest_idx: np.ndarray | None = None
        self.denominator = sw
        if not positive.all():
            self.positive, self.nearest_idx = positive, np.argmin(d2, axis=1)
            self.denominator = np.where(positive, sw, 1.0)

    def interpolate(self, labels: np.ndarray) -> np.ndarray:
        labels = np.asarray(labels, dtype=float)
        with np.errstate(invalid="ignore", divide="ignore"):
            num = np.einsum("ij,j->i", self.w, labels)
            val = num / self.denominator
            if self.positive is not None:
                # every weight can underflow far from all samples (d^2 > ~700): fall back to
                # the nearest sample
                val = np.where(self.positive, val, labels[self.nearest_idx])
        return val if self.hit is None else np.where(self.hit, labels[self.idx], val)


def adaptive_weight(d2_samples: np.ndarray, labels: np.ndarray, delta: float) -> float:
    """Adaptive weight ``(1 - sigma) delta`` of a label penalty in the acquisition.

    ``sigma`` is the leave-one-out root-mean-square error of the IDW label interpolant over the
    samples (C-GLISp): the less predictable the labels, the smaller the weight. ``d2_samples`` is
    the (N, N) squared-distance matrix between samples; the weight is clipped at 0. (The
    reference code computes the weights as ``sum(-d) / d`` here, a typo for ``exp(-d) / d``;
    this uses the documented weights.)
    """
    labels = np.asarray(labels, dtype=float)
    n = labels.size
    if n < 2:
        return float(delta)
    err = np.empty(n)
    keep = ~np.eye(n, dtype=bool)
    for i in range(n):
        others = keep[i]
        err[i] = interpolate_labels(d2_samples[i : i + 1, others], labels[others])[0] - labels[i]
    sigma = float(np.sqrt(np.sum(err**2) / (n - 1)))
    return max(0.0, 1.0 - sigma) * float(delta)
