"""RBF surrogate fitted to pairwise preferences, and its leave-one-out self-calibration.

The surrogate is ``fhat(x) = sum_h beta_h phi(eps ||x - x_h||)`` with the inverse quadratic RBF
``phi(r) = 1 / (1 + r^2)`` (the GLISp/C-GLISp default). The coefficients come from the linear
program of Bemporad & Piga (2021), used unchanged by C-GLISp::

    min  sum_k c_k s_k + 1e-6 ||beta||_1
    s.t. fhat(x_a) - fhat(x_b) <= -sigma + s_k      x_a preferred to x_b
         |fhat(x_a) - fhat(x_b)| <= sigma + s_k     x_a and x_b judged about the same
         s_k >= 0

with ``sigma`` the separation margin and ``c_k = 10`` for comparisons that involve the current
best sample (1 otherwise). The RBF shape ``eps = eps0 * theta`` is recalibrated at a few
iterations by leave-one-out cross-validation over a grid of ``theta``.

The single fit per iteration goes through ``scipy.optimize.linprog`` (HiGHS). Cross-validation
needs about ten LPs per sample per calibration (~500 at 50 samples); linprog cannot warm-start and
costs ~2.5 ms each, so those LPs use HiGHS directly through ``highspy`` with hot starts (each
held-out sample is a bound change of the full model), ~10x faster.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import highspy
import numpy as np
from scipy import sparse
from scipy.optimize import linprog

L1_WEIGHT = 1e-6  #: weight of ||beta||_1 in the LP (reference value)
BEST_WEIGHT = 10.0  #: slack weight of comparisons involving the current best (reference value)


def _silence_highs_banner() -> None:
    # HiGHS prints a copyright banner from C++ on the first Highs() of a process, below Python's
    # sys.stdout; create that first instance with file descriptor 1 redirected to /dev/null.
    try:
        fd = os.dup(1)
    except OSError:  # no stdout at all
        highspy.Highs()
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            highspy.Highs()
    finally:
        os.dup2(fd, 1)
        os.close(fd)


_silence_highs_banner()


def inverse_quadratic(r2: np.ndarray, eps: float) -> np.ndarray:
    """Inverse quadratic RBF ``1 / (1 + eps^2 r^2)`` of squared distances ``r2``."""
    return 1.0 / (1.0 + eps * eps * r2)


def matvec(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``A @ v`` without BLAS: the matrices here are small, and a threaded BLAS would only spin
    up threads on a machine shared with simulations (measured: 2x CPU time for no speed-up)."""
    return np.einsum("ij,j->i", A, v)


def sq_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Matrix of squared Euclidean distances between the rows of ``a`` and of ``b``."""
    diff = a[:, None, :] - b[None, :, :]
    return np.einsum("ijk,ijk->ij", diff, diff)


@dataclass(frozen=True)
class Comparisons:
    """Preference data over samples 0..n-1.

    ``strict[k] = (a, b)`` means sample ``a`` was preferred to sample ``b``; ``equal[k] = (a, b)``
    means they were judged about the same; ``best`` is the index of the current best sample.
    """

    strict: np.ndarray  # (m, 2) int
    equal: np.ndarray  # (meq, 2) int
    best: int

    @classmethod
    def from_lists(cls, strict, equal, best: int) -> Comparisons:
        s = np.asarray(strict, dtype=int).reshape(-1, 2)
        e = np.asarray(equal, dtype=int).reshape(-1, 2)
        return cls(s, e, int(best))


def _lp_matrices(M: np.ndarray, cmp: Comparisons, sepvalue: float):
    """Dense LP data (c, A_ub, b_ub) over variables [beta+, beta-, slacks]."""
    n = M.shape[0]
    m, meq = len(cmp.strict), len(cmp.equal)
    nv = 2 * n + m + meq
    rows = m + 2 * meq
    A = np.zeros((rows, nv))
    b = np.empty(rows)
    if m:
        D = M[cmp.strict[:, 0]] - M[cmp.strict[:, 1]]
        A[:m, :n] = D
        A[:m, n : 2 * n] = -D
        A[np.arange(m), 2 * n + np.arange(m)] = -1.0
        b[:m] = -sepvalue
    if meq:
        D = M[cmp.equal[:, 0]] - M[cmp.equal[:, 1]]
        r = m + 2 * np.arange(meq)
        A[r, :n] = D
        A[r, n : 2 * n] = -D
        A[r + 1, :n] = -D
        A[r + 1, n : 2 * n] = D
        A[r, 2 * n + m + np.arange(meq)] = -1.0
        A[r + 1, 2 * n + m + np.arange(meq)] = -1.0
        b[m:] = sepvalue
    c = np.full(nv, L1_WEIGHT)
    c[2 * n :] = 1.0
    pairs = np.vstack([cmp.strict, cmp.equal])
    if len(pairs):
        c[2 * n + np.flatnonzero(np.any(pairs == cmp.best, axis=1))] = BEST_WEIGHT
    return c, A, b


def fit_preferences(M: np.ndarray, cmp: Comparisons, sepvalue: float) -> np.ndarray:
    """RBF coefficients ``beta`` (shape (n,)) fitting the preferences; ``M`` is the RBF matrix."""
    n = M.shape[0]
    if len(cmp.strict) + len(cmp.equal) == 0:
        return np.zeros(n)
    c, A, b = _lp_matrices(M, cmp, sepvalue)
    res = linprog(c, A_ub=A, b_ub=b, bounds=(0, None), method="highs")
    if res.x is None:  # cannot happen for this always-feasible bounded LP; keep a clear message
        raise RuntimeError(f"preference LP failed: {res.message}")
    return res.x[:n] - res.x[n : 2 * n]


class _LooLP:
    """The full preference LP in HiGHS; a held-out sample is removed by bound changes."""

    def __init__(self, M: np.ndarray, cmp: Comparisons, sepvalue: float) -> None:
        c, A, b = _lp_matrices(M, cmp, sepvalue)
        self.n = M.shape[0]
        self.m = len(cmp.strict)
        self.c, self.A, self.b = c, A, b
        inf = highspy.kHighsInf
        lp = highspy.HighsLp()
        lp.num_col_ = A.shape[1]
        lp.num_row_ = A.shape[0]
        lp.col_cost_ = c
        lp.col_lower_ = np.zeros(A.shape[1])
        lp.col_upper_ = np.full(A.shape[1], inf)
        lp.row_lower_ = np.full(A.shape[0], -inf)
        lp.row_upper_ = b
        csc = sparse.csc_matrix(A)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = csc.indptr.astype(np.int32)
        lp.a_matrix_.index_ = csc.indices.astype(np.int32)
        lp.a_matrix_.value_ = csc.data
        lp.a_matrix_.num_col_ = A.shape[1]
        lp.a_matrix_.num_row_ = A.shape[0]
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("threads", 1)
        h.passModel(lp)
        self.h = h
        # rows of each pair: strict k -> [k]; equal k -> [m + 2k, m + 2k + 1]
        self.pair_rows = [np.array([k]) for k in range(self.m)] + [
            np.array([self.m + 2 * k, self.m + 2 * k + 1]) for k in range(len(cmp.equal))
        ]

    def solve_without(self, i: int, pair_idx: np.ndarray) -> np.ndarray:
        """Coefficients with sample ``i`` and the comparisons ``pair_idx`` removed (beta_i = 0)."""
        h, n, inf = self.h, self.n, highspy.kHighsInf
        cols = np.array([i, n + i], dtype=np.int32)
        rows = (
            np.concatenate([self.pair_rows[k] for k in pair_idx]).astype(np.int32)
            if len(pair_idx)
            else np.zeros(0, dtype=np.int32)
        )
        h.changeColsBounds(2, cols, np.zeros(2), np.zeros(2))
        if rows.size:
            # highspy's stub (1.16) omits changeRowsBounds, which the binding has
            h.changeRowsBounds(  # type: ignore[attr-defined]
                rows.size, rows, np.full(rows.size, -inf), np.full(rows.size, inf)
            )
        h.run()
        status = h.getModelStatus()
        x = np.asarray(h.getSolution().col_value)
        h.changeColsBounds(2, cols, np.zeros(2), np.full(2, inf))
        if rows.size:
            h.changeRowsBounds(  # type: ignore[attr-defined]  # (stub, as above)
                rows.size, rows, np.full(rows.size, -inf), self.b[rows]
            )
        if status != highspy.HighsModelStatus.kOptimal:
            # hot start gave up (rare, ill-conditioned RBF matrix at extreme theta): solve the
            # reduced LP from scratch with linprog
            keep = np.ones(self.b.size, dtype=bool)
            keep[rows] = False
            bounds = np.column_stack([np.zeros(self.c.size), np.full(self.c.size, np.inf)])
            bounds[cols, 1] = 0.0
            res = linprog(self.c, A_ub=self.A[keep], b_ub=self.b[keep], bounds=bounds,
                          method="highs")
            if res.x is None:
                raise RuntimeError(f"preference LP (cross-validation) failed: {res.message}")
            x = res.x
        return x[:n] - x[n : 2 * n]


def loo_success(M: np.ndarray, cmp: Comparisons, sepvalue: float) -> float:
    """Fraction of held-out comparisons the surrogate predicts correctly (leave-one-out).

    Every sample but the current best is removed in turn together with its comparisons; the
    surrogate refitted on the rest must reproduce each removed comparison (``fhat(a) <=
    fhat(b) - sigma`` for a strict preference, ``|fhat(a) - fhat(b)| <= sigma`` for a tie).
    """
    n = M.shape[0]
    pairs = np.vstack([cmp.strict, cmp.equal])
    is_strict = np.arange(len(pairs)) < len(cmp.strict)
    if len(pairs) == 0:
        return 0.0
    lp = _LooLP(M, cmp, sepvalue)
    ok = total = 0
    for i in range(n):
        if i == cmp.best:
            continue
        idx = np.flatnonzero(np.any(pairs == i, axis=1))
        if idx.size == 0:
            continue
        beta = lp.solve_without(i, idx)
        fh = matvec(M, beta)  # beta_i = 0, so fh[i] is the held-out prediction at sample i
        a, b = pairs[idx, 0], pairs[idx, 1]
        diff = fh[a] - fh[b]
        good = np.where(is_strict[idx], diff <= -sepvalue, np.abs(diff) <= sepvalue)
        ok += int(np.count_nonzero(good))
        total += idx.size
    return ok / total if total else 0.0


def calibrate_theta(
    r2: np.ndarray, cmp: Comparisons, eps0: float, thetas: np.ndarray, sepvalue: float
) -> int:
    """Index into ``thetas`` of the RBF shape scale with the best leave-one-out success.

    Ties go to the ``theta`` closest to 1 (reference rule). ``r2`` is the matrix of squared
    distances between all samples (scaled units).
    """
    best_k, best_rate = 0, -1.0
    for k, th in enumerate(thetas):
        rate = loo_success(inverse_quadratic(r2, eps0 * th), cmp, sepvalue)
        if rate > best_rate or (
            rate == best_rate and (th - 1.0) ** 2 < (thetas[best_k] - 1.0) ** 2
        ):
            best_k, best_rate = k, rate
    return best_k
