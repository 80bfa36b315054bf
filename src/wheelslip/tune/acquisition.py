"""C-GLISp acquisition function and its global minimisation.

``a(x) = fhat(x) / dF - delta_E z(x) + delta_G (1 - Ghat(x)) + delta_S (1 - Shat(x))``

with ``fhat`` the preference surrogate, ``dF`` its range over the samples, ``z`` the IDW
exploration term and ``Ghat``/``Shat`` the IDW interpolants of the feasibility and satisfaction
labels (Zhu, Piga & Bemporad, IEEE TCST 2022).

The reference code minimises ``a`` with one particle-swarm run. Here the minimiser combines a
scrambled Sobol sample of the box, one differential-evolution run, Nelder-Mead polishing from
the best distinct points and, for integer variables, a neighbour search over the integer levels
(integer variables are rounded inside the objective and held fixed while polishing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import differential_evolution, minimize
from scipy.stats import qmc

from wheelslip.tune.design import Box
from wheelslip.tune.idw import TOL, exploration, interpolate_labels
from wheelslip.tune.rbf import inverse_quadratic, matvec, sq_distances


@dataclass(frozen=True)
class Acquisition:
    """Vectorised acquisition over scaled points; call with an array of shape (K, n)."""

    samples: np.ndarray  # (N, n) scaled
    beta: np.ndarray  # (N,) RBF coefficients
    eps: float  # RBF shape
    dF: float  # surrogate range over the samples (>= epsDeltaF)
    delta_e: float
    delta_g: float
    delta_s: float
    feasible: np.ndarray  # (N,) 0/1
    satisfactory: np.ndarray  # (N,) 0/1
    scale: bool = False
    progress: float = 0.0
    best_density: float = 0.0
    #: (M, n) samples proposed but not answered: they count in the exploration term only
    pending: np.ndarray | None = None

    @property
    def explored(self) -> np.ndarray:
        """Samples and pending samples: the points the exploration term keeps away from."""
        if self.pending is None or len(self.pending) == 0:
            return self.samples
        return np.vstack([self.samples, self.pending])

    def surrogate(self, P: np.ndarray) -> np.ndarray:
        """Preference surrogate ``fhat`` at the rows of ``P``."""
        d2 = sq_distances(np.atleast_2d(P), self.samples)
        return matvec(inverse_quadratic(d2, self.eps), self.beta)

    def __call__(self, P: np.ndarray) -> np.ndarray:
        P = np.atleast_2d(P)
        d2 = sq_distances(P, self.samples)
        fhat = matvec(inverse_quadratic(d2, self.eps), self.beta)
        d2z = d2 if self.pending is None or len(self.pending) == 0 else np.hstack(
            [d2, sq_distances(P, self.pending)])
        z = exploration(
            d2z, scale=self.scale, progress=self.progress, best_density=self.best_density
        )
        a = fhat / self.dF - self.delta_e * z
        if self.delta_g:
            a = a + self.delta_g * (1.0 - interpolate_labels(d2, self.feasible))
        if self.delta_s:
            a = a + self.delta_s * (1.0 - interpolate_labels(d2, self.satisfactory))
        return a


def _distinct_best(P: np.ndarray, values: np.ndarray, k: int, radius: float) -> np.ndarray:
    """Rows of ``P`` with the ``k`` lowest values, at least ``radius`` apart from each other."""
    chosen: list[int] = []
    for i in np.argsort(values, kind="stable"):
        if all(np.sum((P[i] - P[j]) ** 2) >= radius**2 for j in chosen):
            chosen.append(int(i))
            if len(chosen) == k:
                break
    return P[chosen]


def minimize_acquisition(
    acq: Acquisition,
    box: Box,
    rng: np.random.Generator,
    *,
    n_sample: int = 2048,
    n_starts: int = 8,
    de_maxiter: int = 60,
) -> np.ndarray:
    """Global minimiser (scaled units, on the integer grid) of ``acq`` over [-1, 1]^n.

    Points that coincide with an existing sample are skipped unless nothing else was found:
    comparing a sample with itself teaches nothing.
    """
    n = box.dim
    cont = np.flatnonzero(~box.integer)
    ints = np.flatnonzero(box.integer)

    def fvec(P: np.ndarray) -> np.ndarray:
        return acq(box.project(P))

    sobol = qmc.Sobol(d=n, scramble=True, rng=rng)
    P = box.project(2.0 * sobol.random(n_sample) - 1.0)
    vals = acq(P)
    candidates = [_distinct_best(P, vals, n_starts, radius=0.1)]

    de = differential_evolution(
        lambda Z: fvec(Z.T),
        bounds=[(-1.0, 1.0)] * n,
        maxiter=de_maxiter,
        popsize=15,
        tol=1e-8,
        rng=rng,
        polish=False,
        vectorized=True,
        updating="deferred",
    )
    candidates.append(box.project(de.x)[None, :])
    starts = np.vstack(candidates)

    def polish(s: np.ndarray) -> np.ndarray:
        s = box.project(s)
        if cont.size == 0:
            return s

        def f(y: np.ndarray) -> float:
            full = s.copy()
            full[cont] = y
            return float(acq(full[None, :])[0])

        # Nelder-Mead, not L-BFGS-B: the acquisition has kinks at the samples, and scipy's
        # L-BFGS-B calls LAPACK, whose OpenBLAS threads then spin on a shared machine.
        res = minimize(
            f, s[cont], method="Nelder-Mead", bounds=[(-1.0, 1.0)] * cont.size,
            options={"xatol": 1e-6, "fatol": 1e-9, "maxfev": 150 * cont.size,
                     "initial_simplex": _simplex(s[cont], 0.05)},
        )
        out = s.copy()
        out[cont] = res.x if res.fun <= f(s[cont]) else s[cont]
        return box.project(out)

    polished = [polish(s) for s in starts]
    if ints.size:
        polished = [_integer_neighbours(s, acq, box, ints, polish) for s in polished]
    allc = np.vstack([starts, np.vstack(polished), P])
    allv = acq(allc)
    fresh = sq_distances(allc, acq.explored).min(axis=1) >= TOL
    if fresh.any():
        allc, allv = allc[fresh], allv[fresh]
    return allc[int(np.argmin(allv))]


def _simplex(y: np.ndarray, size: float) -> np.ndarray:
    """Initial Nelder-Mead simplex of edge ``size`` around ``y``, kept inside [-1, 1]."""
    pts = np.repeat(y[None, :], y.size + 1, axis=0)
    for i in range(y.size):
        pts[i + 1, i] += size if y[i] + size <= 1.0 else -size
    return pts


def _integer_neighbours(s, acq, box: Box, ints: np.ndarray, polish, max_rounds: int = 30):
    """Greedy pattern search over the integer levels, then one polish of the continuous part.

    Each round evaluates, in one vectorised call, the moves of +-1, +-2, +-4, ... levels along
    each integer variable and takes the best improving one.
    """
    levels = np.round(box.upper - box.lower).astype(int)
    move_list: list[np.ndarray] = []
    for k in ints:
        step = 1
        while step <= levels[k]:
            for sign in (-1.0, 1.0):
                m = np.zeros(box.dim)
                m[k] = sign * step / box.half[k]
                move_list.append(m)
            step *= 2
    moves = np.array(move_list)
    best, fbest = s, float(acq(s[None, :])[0])
    for _ in range(max_rounds):
        trials = best[None, :] + moves
        trials = box.project(trials[np.all(np.abs(trials) <= 1.0 + 1e-12, axis=1)])
        if len(trials) == 0:
            break
        v = acq(trials)
        i = int(np.argmin(v))
        if v[i] >= fbest:
            break
        best, fbest = trials[i], float(v[i])
    polished = polish(best)
    return polished if float(acq(polished[None, :])[0]) <= fbest else best
