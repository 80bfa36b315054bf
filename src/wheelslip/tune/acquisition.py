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
from scipy.stats import qmc

from wheelslip.tune.design import Box
from wheelslip.tune.idw import TOL, LabelWeights, exploration_masked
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
        # the exploration term keeps away from the pending samples too; the labels' weights
        # are those of the samples alone (the first columns)
        d2z = d2 if self.pending is None or len(self.pending) == 0 else np.hstack(
            [d2, sq_distances(P, self.pending)])
        mask_z = d2z < TOL
        safe_z = np.where(mask_z, 1.0, d2z)
        n = d2.shape[1]
        mask, safe = mask_z[:, :n], safe_z[:, :n]
        z = exploration_masked(
            mask_z, safe_z, scale=self.scale, progress=self.progress,
            best_density=self.best_density,
        )
        a = fhat / self.dF - self.delta_e * z
        if self.delta_g or self.delta_s:
            # the label interpolants share their weights (same points, same samples)
            weights = LabelWeights(d2, mask, safe)
            if self.delta_g:
                a = a + self.delta_g * (1.0 - weights.interpolate(self.feasible))
            if self.delta_s:
                a = a + self.delta_s * (1.0 - weights.interpolate(self.satisfactory))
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

    de_x = _differential_evolution(fvec, n, rng, maxiter=de_maxiter, popsize=15, tol=1e-8)
    candidates.append(box.project(de_x)[None, :])
    starts = np.vstack(candidates)

    polished = _polish_all([box.project(s) for s in starts], acq, box, cont)
    if ints.size:
        polished = _integer_neighbours_all(polished, acq, box, cont, ints)
    allc = np.vstack([starts, np.vstack(polished)])
    # the rows of P were evaluated above (row by row the same arithmetic as in one block)
    allv = np.concatenate([acq(allc), vals])
    allc = np.vstack([allc, P])
    fresh = sq_distances(allc, acq.explored).min(axis=1) >= TOL
    if fresh.any():
        allc, allv = allc[fresh], allv[fresh]
    return allc[int(np.argmin(allv))]


def _polish_all(starts: list[np.ndarray], acq, box: Box, cont: np.ndarray) -> list[np.ndarray]:
    """Nelder-Mead over the continuous variables from each (projected) start, integer variables
    held fixed; the result or, when no better, the start, projected.

    Nelder-Mead, not L-BFGS-B: the acquisition has kinks at the samples, and scipy's L-BFGS-B
    calls LAPACK, whose OpenBLAS threads then spin on a shared machine. The runs are independent
    and advance in lockstep, so each step evaluates the acquisition once for all of them.
    Without continuous variables the starts are returned (projected).
    """
    if cont.size == 0:
        return [box.project(s) for s in starts]
    runs = [_nelder_mead(_simplex(s[cont], 0.05), xatol=1e-6, fatol=1e-9,
                         maxfev=150 * cont.size) for s in starts]
    results: list[tuple[np.ndarray, float]] = [None] * len(runs)  # type: ignore[list-item]
    first: dict[int, float] = {}  # value at the start itself: the simplex's first vertex
    active = list(range(len(runs)))
    points = {i: next(runs[i]) for i in active}
    while active:
        block = np.array([starts[i] for i in active])
        block[:, cont] = np.array([points[i] for i in active])
        values = acq(block)
        still = []
        for i, v in zip(active, values, strict=True):
            fx = float(v)
            first.setdefault(i, fx)
            try:
                points[i] = runs[i].send(fx)
                still.append(i)
            except StopIteration as stop:
                results[i] = stop.value
        active = still
    out = []
    for i, s in enumerate(starts):
        x, fun = results[i]
        p = s.copy()
        p[cont] = x if fun <= first[i] else s[cont]
        out.append(box.project(p))
    return out


def _simplex(y: np.ndarray, size: float) -> np.ndarray:
    """Initial Nelder-Mead simplex of edge ``size`` around ``y``, kept inside [-1, 1]."""
    pts = np.repeat(y[None, :], y.size + 1, axis=0)
    for i in range(y.size):
        pts[i + 1, i] += size if y[i] + size <= 1.0 else -size
    return pts


def _integer_neighbours_all(starts: list[np.ndarray], acq, box: Box, cont: np.ndarray,
                            ints: np.ndarray, max_rounds: int = 30) -> list[np.ndarray]:
    """Greedy pattern search over the integer levels from each start, then one polish of the
    continuous part (kept when no worse than the search's best).

    Each round evaluates the moves of +-1, +-2, +-4, ... levels along each integer variable and
    takes the best improving one. The searches are independent; each round evaluates the
    acquisition once for all of them.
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
    best = list(starts)
    fbest = [float(v) for v in acq(np.array(starts))]
    active = list(range(len(starts)))
    for _ in range(max_rounds):
        blocks = {}
        for i in active:
            trials = best[i][None, :] + moves
            trials = box.project(trials[np.all(np.abs(trials) <= 1.0 + 1e-12, axis=1)])
            if len(trials):
                blocks[i] = trials
        if not blocks:
            break
        values = acq(np.vstack(list(blocks.values())))
        active, at = [], 0
        for i, trials in blocks.items():
            v = values[at : at + len(trials)]
            at += len(trials)
            j = int(np.argmin(v))
            if v[j] < fbest[i]:
                best[i], fbest[i] = trials[j], float(v[j])
                active.append(i)
        if not active:
            break
    polished = _polish_all([box.project(b) for b in best], acq, box, cont)
    fpol = acq(np.array(polished))
    return [p if float(fp) <= fb else b
            for p, fp, fb, b in zip(polished, fpol, fbest, best, strict=True)]


class _MaxFev(Exception):
    """The evaluation budget of a Nelder-Mead run is used up."""


def _nelder_mead(sim: np.ndarray, *, xatol: float, fatol: float, maxfev: int):
    """Bounded Nelder-Mead on [-1, 1]^N from the initial simplex ``sim``, as a generator.

    It yields each point to evaluate, receives its value through ``send`` and returns ``(x,
    fun)``. The steps, their floating-point arithmetic and the stopping rules are those of
    ``scipy.optimize.minimize(method="Nelder-Mead", bounds=[(-1, 1)] * N, options={"xatol":
    xatol, "fatol": fatol, "maxfev": maxfev, "initial_simplex": sim})`` (scipy 1.17), so the
    runs give the same points bit for bit; as a generator, several runs can be evaluated
    together. Its steps follow scipy's ``_minimize_neldermead`` (scipy.optimize._optimize,
    BSD-3-Clause, Copyright (c) 2001-2002 Enthought, Inc. and 2003- SciPy Developers).
    """
    # numpy's functions without their Python-level dispatch (the same ufuncs and reductions;
    # np.clip(x, lo, hi) is maximum then minimum for values that are not NaN)
    add_reduce, absolute = np.add.reduce, np.absolute

    def clip(x, lo, hi):
        return np.minimum(np.maximum(x, lo), hi)

    rho, chi, psi, sigma = 1, 2, 0.5, 0.5
    N = sim.shape[1]
    lower_bound, upper_bound = np.full(N, -1.0), np.full(N, 1.0)
    sim = np.asarray(sim, dtype=float).copy()
    sim = np.where(sim > upper_bound, 2 * upper_bound - sim, sim)
    sim = clip(sim, lower_bound, upper_bound)
    fsim = np.full((N + 1,), np.inf, dtype=float)
    calls = [0]  # evaluations asked for so far

    def ask(x):
        """The value of ``x`` from the caller, within the budget (else _MaxFev)."""
        if calls[0] >= maxfev:
            raise _MaxFev
        calls[0] += 1
        return (yield x)

    try:
        for k in range(N + 1):
            fsim[k] = yield from ask(sim[k].copy())
    except _MaxFev:
        pass
    ind = fsim.argsort()
    sim = sim.take(ind, 0)
    fsim = fsim.take(ind, 0)
    ind = fsim.argsort()  # (scipy sorts twice here; kept: ties then order as in scipy)
    fsim = fsim.take(ind, 0)
    sim = sim.take(ind, 0)

    while calls[0] < maxfev:  # (maxiter is infinite when only maxfev is given)
        try:
            if (absolute(sim[1:] - sim[0]).max() <= xatol and
                    absolute(fsim[0] - fsim[1:]).max() <= fatol):
                break
            xbar = add_reduce(sim[:-1], 0) / N
            xr = clip((1 + rho) * xbar - rho * sim[-1], lower_bound, upper_bound)
            fxr = yield from ask(xr)
            doshrink = 0
            if fxr < fsim[0]:
                xe = clip((1 + rho * chi) * xbar - rho * chi * sim[-1], lower_bound,
                             upper_bound)
                fxe = yield from ask(xe)
                if fxe < fxr:
                    sim[-1] = xe
                    fsim[-1] = fxe
                else:
                    sim[-1] = xr
                    fsim[-1] = fxr
            elif fxr < fsim[-2]:
                sim[-1] = xr
                fsim[-1] = fxr
            else:
                if fxr < fsim[-1]:  # contraction
                    xc = clip((1 + psi * rho) * xbar - psi * rho * sim[-1], lower_bound,
                                 upper_bound)
                    fxc = yield from ask(xc)
                    if fxc <= fxr:
                        sim[-1] = xc
                        fsim[-1] = fxc
                    else:
                        doshrink = 1
                else:  # inside contraction
                    xcc = clip((1 - psi) * xbar + psi * sim[-1], lower_bound, upper_bound)
                    fxcc = yield from ask(xcc)
                    if fxcc < fsim[-1]:
                        sim[-1] = xcc
                        fsim[-1] = fxcc
                    else:
                        doshrink = 1
                if doshrink:
                    for j in range(1, N + 1):
                        sim[j] = sim[0] + sigma * (sim[j] - sim[0])
                        sim[j] = clip(sim[j], lower_bound, upper_bound)
                        fsim[j] = yield from ask(sim[j].copy())
        except _MaxFev:
            pass
        ind = fsim.argsort()
        sim = sim.take(ind, 0)
        fsim = fsim.take(ind, 0)
    return sim[0], float(fsim.min())


def _differential_evolution(f, n: int, rng: np.random.Generator, *, maxiter: int,
                            popsize: int, tol: float) -> np.ndarray:
    """Minimiser over [-1, 1]^n of the vectorised ``f`` (rows in, values out) by differential
    evolution.

    The steps, the random draws in their order and the arithmetic are those of
    ``scipy.optimize.differential_evolution(lambda Z: f(Z.T), bounds=[(-1, 1)] * n,
    maxiter=maxiter, popsize=popsize, tol=tol, rng=rng, polish=False, vectorized=True,
    updating="deferred")`` (scipy 1.17: strategy best1bin, dithered mutation in [0.5, 1),
    recombination 0.7, Latin-hypercube initial population, no constraints), so it returns the
    same point bit for bit, without scipy's per-member bookkeeping in Python. Its steps follow
    scipy's ``DifferentialEvolutionSolver`` (scipy.optimize._differentialevolution,
    BSD-3-Clause, Copyright (c) 2001-2002 Enthought, Inc. and 2003- SciPy Developers).
    """
    limits = np.array([(-1.0, 1.0)] * n, dtype=float).T
    scale_arg1 = 0.5 * (limits[0] + limits[1])
    scale_arg2 = np.fabs(limits[0] - limits[1])
    m = max(5, popsize * n)
    recombination = 0.7

    def scaled(trial: np.ndarray) -> np.ndarray:
        return scale_arg1 + (trial - 0.5) * scale_arg2

    def energies(population: np.ndarray) -> np.ndarray:
        out = np.full(len(population), np.inf)
        out[0:len(population)] = np.squeeze(list(np.atleast_1d(f(scaled(population)))))
        return out

    def promote_lowest(population: np.ndarray, energy: np.ndarray) -> None:
        low = int(np.argmin(energy))
        swap, back = np.array([0, low]), np.array([low, 0])
        energy[swap] = energy[back]
        population[swap, :] = population[back, :]

    # Latin-hypercube initial population
    segsize = 1.0 / m
    samples = (segsize * rng.uniform(size=(m, n))
               + np.linspace(0.0, 1.0, m, endpoint=False)[:, np.newaxis])
    population = np.zeros_like(samples)
    for j in range(n):
        order = rng.permutation(range(m))
        population[:, j] = samples[order, j]
    energy = np.full(m, np.inf)
    index = np.arange(m)
    members = np.arange(m)

    if np.all(np.isinf(energy)):
        energy[:] = energies(population)
        promote_lowest(population, energy)
    shuffle = rng.shuffle
    drawn = np.empty((m, 3), dtype=index.dtype)
    for _ in range(maxiter):
        if np.all(np.isinf(energy)):
            energy[:] = energies(population)
            promote_lowest(population, energy)
        scale = rng.uniform(0.5, 1.0)
        # mutation best1bin: two distinct members other than the candidate, from one shuffle
        # of the index array per candidate
        for c in range(m):
            shuffle(index)
            drawn[c] = index[:3]
        first = drawn[:, 0] == members
        r0 = np.where(first, drawn[:, 1], drawn[:, 0])
        r1 = np.where(first | (drawn[:, 1] == members), drawn[:, 2], drawn[:, 1])
        bprime = population[0] + scale * (population[r0] - population[r1])
        fill_point = rng.integers(n, high=None, size=m, dtype="int64", endpoint=False)
        crossovers = rng.uniform(size=(m, n)) < recombination
        crossovers[members, fill_point[members]] = True
        trial = np.where(crossovers, bprime, np.copy(population[members]))
        mask = np.bitwise_or(trial > 1, trial < 0)
        if oob := np.count_nonzero(mask):
            trial[mask] = rng.uniform(size=oob)
        trial_energy = energies(trial)
        accept = trial_energy <= energy  # every member feasible: scipy's _accept_trial
        population = np.where(accept[:, np.newaxis], trial, population)
        energy = np.where(accept, trial_energy, energy)
        promote_lowest(population, energy)
        if not np.any(np.isinf(energy)) and np.std(energy) <= 0 + tol * np.abs(np.mean(energy)):
            break
    return scaled(population[0])
