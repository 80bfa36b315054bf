"""Building blocks of C-GLISp: scaling, design, preference LP, calibration, IDW, acquisition."""

import numpy as np
import pytest
from scipy.optimize import linprog

from wheelslip.errors import TunerError
from wheelslip.tune.acquisition import Acquisition, minimize_acquisition
from wheelslip.tune.design import Box, latin_hypercube
from wheelslip.tune.idw import adaptive_weight, exploration, interpolate_labels
from wheelslip.tune.rbf import (
    Comparisons,
    _LooLP,
    _lp_matrices,
    calibrate_theta,
    fit_preferences,
    inverse_quadratic,
    loo_success,
    sq_distances,
)


def greedy_comparisons(f):
    """Comparisons as C-GLISp collects them: each sample against the best so far."""
    best, strict = 0, []
    for k in range(1, len(f)):
        if f[k] < f[best]:
            strict.append((k, best))
            best = k
        else:
            strict.append((best, k))
    return Comparisons.from_lists(strict, [], best)


# ----------------------------------------------------------------------------- design
def test_box_scaling_round_trip_and_integer_grid():
    box = Box([-10.0, 1.0], [-2.0, 40.0], integer=[1])
    s = np.array([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.0]])
    x = box.from_unit(s)
    np.testing.assert_allclose(x[:2], [[-10.0, 1.0], [-2.0, 40.0]])
    assert x[2, 1] == np.round(x[2, 1])  # 20.5 rounds onto the grid
    p = box.project(np.array([0.3, 0.3]))
    np.testing.assert_array_equal(box.from_unit(p), box.from_unit(box.project(p)))
    assert box.from_unit(p)[1] == np.round(box.from_unit(p)[1])


@pytest.mark.parametrize(
    "lower, upper, integer, match",
    [
        ([0.0, 1.0], [1.0, 1.0], (), r"bounds\[1\]: expected lower < upper"),
        ([2.0], [1.0], (), r"bounds\[0\]"),
        ([0.0, 0.0], [1.0], (), "same non-zero length"),
        ([0.0], [np.inf], (), "finite"),
        ([0.0, 0.5], [1.0, 3.0], (1,), r"bounds\[1\]: integer variable needs integral bounds"),
        ([0.0], [1.0], (3,), "integer: expected indices"),
        ([0.0], [1.0], ("a",), "integer: expected variable indices"),
    ],
)
def test_box_refuses_bad_bounds(lower, upper, integer, match):
    with pytest.raises(TunerError, match=match) as e:
        Box(lower, upper, integer)
    assert "\n" not in str(e.value)


def test_latin_hypercube_has_one_point_per_stratum():
    box = Box([0.0, -5.0, 10.0], [1.0, 5.0, 20.0])
    n = 13
    s = latin_hypercube(box, n, np.random.default_rng(4))
    assert s.shape == (n, 3) and np.all(np.abs(s) <= 1.0)
    strata = np.floor((s + 1.0) / 2.0 * n).astype(int)
    for j in range(3):
        assert sorted(strata[:, j]) == list(range(n))
    np.testing.assert_array_equal(s, latin_hypercube(box, n, np.random.default_rng(4)))


@pytest.mark.parametrize("seed", [0, 5])
def test_a_remembered_design_is_scipys_draw_and_leaves_the_generator_as_it_would(seed):
    # drawn again from the same state (a replay, a resume) it comes from memory: the same points
    # as scipy draws them, the generator where scipy's draw leaves it, and a copy each time
    from scipy.stats import qmc

    box = Box([0.0, 0.0], [1.0, 1.0])
    ref_rng = np.random.default_rng(seed)
    ref = 2.0 * qmc.LatinHypercube(d=2, optimization="random-cd", rng=ref_rng).random(6) - 1.0
    for _ in range(2):
        rng = np.random.default_rng(seed)
        s = latin_hypercube(box, 6, rng)
        np.testing.assert_array_equal(s, box.project(ref))
        assert rng.bit_generator.state == ref_rng.bit_generator.state
        s[:] = 9.0  # the caller's own copy
    other = latin_hypercube(box, 6, np.random.default_rng(seed + 100))
    assert not np.array_equal(other, box.project(ref))


# ----------------------------------------------------------------------------- preference LP
def test_lp_fit_reproduces_consistent_preferences():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (20, 2))
    f = np.sum((X - 0.3) ** 2, axis=1)
    cmp = greedy_comparisons(f)
    sep = 0.02
    M = inverse_quadratic(sq_distances(X, X), 1.0)
    fh = M @ fit_preferences(M, cmp, sep)
    for a, b in cmp.strict:
        assert fh[a] <= fh[b] - sep + 1e-9


def test_lp_fit_handles_ties_within_margin():
    X = np.array([[0.0], [0.5], [-0.7]])
    cmp = Comparisons.from_lists([(0, 2)], [(1, 0)], best=0)
    sep = 0.1
    M = inverse_quadratic(sq_distances(X, X), 1.0)
    fh = M @ fit_preferences(M, cmp, sep)
    assert abs(fh[1] - fh[0]) <= sep + 1e-9
    assert fh[0] <= fh[2] - sep + 1e-9


def lp_objective(M, cmp, sep, beta):
    """Objective of the preference LP at coefficients beta with the smallest feasible slacks."""
    fh = M @ beta
    cost = 1e-6 * np.abs(beta).sum()
    for a, b in cmp.strict:
        cost += (10.0 if cmp.best in (a, b) else 1.0) * max(fh[a] - fh[b] + sep, 0.0)
    for a, b in cmp.equal:
        cost += (10.0 if cmp.best in (a, b) else 1.0) * max(abs(fh[a] - fh[b]) - sep, 0.0)
    return cost


def test_hot_started_leave_one_out_equals_lp_without_the_sample():
    """The bound-change trick must solve the LP of the data with sample i really deleted."""
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, (15, 2))
    f = np.sin(3 * X[:, 0]) + X[:, 1] ** 2
    g = greedy_comparisons(f)
    # reversed copies of some answers (a person contradicting themselves) and a few ties, so
    # that the optimal slacks are not zero whichever sample is held out
    strict = list(map(tuple, g.strict)) + [(b, a) for a, b in g.strict[2:12:3]]
    equal = [(2, 7), (4, 11), (3, 13)]
    cmp = Comparisons.from_lists(strict, equal, g.best)
    sep = 0.05
    M = inverse_quadratic(sq_distances(X, X), 2.0)
    pairs = np.vstack([cmp.strict, cmp.equal])
    lp = _LooLP(M, cmp, sep)
    checked = 0
    for i in range(1, 15):
        if i == cmp.best:
            continue
        idx = np.flatnonzero(np.any(pairs == i, axis=1))
        beta = lp.solve_without(i, idx)
        keep = [k for k in range(len(X)) if k != i]
        new = {old: k for k, old in enumerate(keep)}
        red = Comparisons.from_lists(
            [(new[a], new[b]) for a, b in cmp.strict if i not in (a, b)],
            [(new[a], new[b]) for a, b in cmp.equal if i not in (a, b)],
            new[cmp.best],
        )
        Mr = M[np.ix_(keep, keep)]
        c, A, b = _lp_matrices(Mr, red, sep)
        ref = linprog(c, A_ub=A, b_ub=b, bounds=(0, None), method="highs")
        assert beta[i] == 0.0
        assert ref.fun > 1e-3  # the contradicting ties make this a real test of the slacks
        assert lp_objective(Mr, red, sep, beta[keep]) == pytest.approx(ref.fun, rel=1e-6)
        checked += 1
    assert checked >= 10


def test_loo_success_prefers_reasonable_shape_and_calibration_tie_rule():
    rng = np.random.default_rng(2)
    X = rng.uniform(-1, 1, (25, 2))
    f = np.sum(X**2, axis=1)  # smooth bowl: cross-validation predicts most comparisons
    cmp = greedy_comparisons(f)
    r2 = sq_distances(X, X)
    rate = loo_success(inverse_quadratic(r2, 1.0), cmp, 0.02)
    assert 0.5 < rate <= 1.0
    thetas = np.array([0.5, 0.9, 1.2])
    k = calibrate_theta(r2, cmp, 1.0, thetas, 0.02)
    rates = [loo_success(inverse_quadratic(r2, t), cmp, 0.02) for t in thetas]
    best = max(rates)
    ties = [j for j, r in enumerate(rates) if r == best]
    assert k == min(ties, key=lambda j: (thetas[j] - 1.0) ** 2)


# ----------------------------------------------------------------------------- IDW terms
def test_exploration_is_zero_at_samples_and_grows_away_from_them():
    S = np.array([[0.0, 0.0], [0.5, 0.5]])
    P = np.array([[0.0, 0.0], [0.0, 0.1], [0.0, 0.5], [-1.0, -1.0]])
    z = exploration(sq_distances(P, S))
    assert z[0] == 0.0
    assert 0.0 < z[1] < z[2] < z[3] < np.pi / 2


def test_label_interpolant_matches_labels_at_samples_and_is_bounded():
    S = np.array([[-0.5, 0.0], [0.5, 0.0], [0.0, 0.8]])
    y = np.array([1.0, 0.0, 1.0])
    assert np.array_equal(interpolate_labels(sq_distances(S, S), y), y)
    P = np.random.default_rng(0).uniform(-1, 1, (200, 2))
    v = interpolate_labels(sq_distances(P, S), y)
    assert np.all((v >= 0) & (v <= 1))
    near0 = interpolate_labels(sq_distances(np.array([[-0.49, 0.0]]), S), y)
    assert near0[0] > 0.99


def test_adaptive_weight_from_leave_one_out_error():
    S = np.array([[0.0], [1.0], [3.0]])
    d2 = sq_distances(S, S)
    assert adaptive_weight(d2, np.ones(3), 1.0) == 1.0  # labels perfectly predictable
    y = np.array([1.0, 0.0, 1.0])
    # hand computation: LOO prediction = weighted mean of the two others, w = exp(-d2)/d2
    w = lambda dd: np.exp(-dd) / dd  # noqa: E731
    p0 = (w(1.0) * 0 + w(9.0) * 1) / (w(1.0) + w(9.0))
    p1 = (w(1.0) * 1 + w(4.0) * 1) / (w(1.0) + w(4.0))
    p2 = (w(9.0) * 1 + w(4.0) * 0) / (w(9.0) + w(4.0))
    sigma = np.sqrt(((p0 - 1) ** 2 + (p1 - 0) ** 2 + (p2 - 1) ** 2) / 2)
    assert adaptive_weight(d2, y, 0.5) == pytest.approx(max(0.0, 1 - sigma) * 0.5)


# ----------------------------------------------------------------------------- acquisition
def _random_acquisition(seed=0, n=12):
    rng = np.random.default_rng(seed)
    S = rng.uniform(-1, 1, (n, 2))
    feas = (S[:, 0] ** 2 + S[:, 1] ** 2 < 0.7).astype(float)
    return Acquisition(
        samples=S, beta=rng.normal(size=n), eps=2.0, dF=1.0, delta_e=1.0, delta_g=0.5,
        delta_s=0.0, feasible=feas, satisfactory=np.ones(n), scale=True, progress=0.3,
        best_density=5.0,
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_acquisition_minimiser_beats_a_dense_grid(seed):
    acq = _random_acquisition(seed)
    box = Box([-1.0, -1.0], [1.0, 1.0])
    s = minimize_acquisition(acq, box, np.random.default_rng(seed))
    g = np.linspace(-1, 1, 401)
    G = np.array(np.meshgrid(g, g)).reshape(2, -1).T
    assert acq(s[None])[0] <= acq(G).min() + 1e-6
    assert sq_distances(s[None], acq.samples).min() > 0.0  # never re-proposes a sample


def test_acquisition_minimiser_stays_on_the_integer_grid():
    acq = _random_acquisition(3)
    box = Box([0.0, 1.0], [1.0, 9.0], integer=[1])
    s = minimize_acquisition(acq, box, np.random.default_rng(0))
    x = box.from_unit(s)
    assert x[1] == np.round(x[1]) and 1 <= x[1] <= 9
    # the best over the 9 integer levels on a fine grid of the continuous variable
    g = np.linspace(-1, 1, 801)
    levels = box.to_unit(np.column_stack([np.zeros(9), np.arange(1.0, 10.0)]))[:, 1]
    G = np.array([[a, b] for a in g for b in levels])
    assert acq(s[None])[0] <= acq(G).min() + 1e-6


def _run_generator(gen, f):
    try:
        x = next(gen)
        while True:
            x = gen.send(float(f(x)))
    except StopIteration as stop:
        return stop.value


@pytest.mark.parametrize("maxfev", [1, 2, 3, 5, 8, 13, 40, 300])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_lockstep_nelder_mead_is_scipys_bit_for_bit(maxfev, dim):
    from scipy.optimize import minimize

    from wheelslip.tune.acquisition import _nelder_mead, _simplex

    rng = np.random.default_rng(dim * 1000 + maxfev)
    for _ in range(5):
        c = rng.uniform(-1.5, 1.5, dim)  # minimum possibly outside the bounds

        def f(y, c=c):
            return float(np.sum(np.abs(y - c) ** 1.5) + 0.3 * np.sin(5 * y).sum())

        y0 = rng.uniform(-1.0, 1.0, dim)
        y0[rng.uniform(size=dim) < 0.3] = 1.0  # simplex steps that must turn back inside
        opts = {"xatol": 1e-6, "fatol": 1e-9, "maxfev": maxfev}
        ref = minimize(f, y0, method="Nelder-Mead", bounds=[(-1.0, 1.0)] * dim,
                       options={**opts, "initial_simplex": _simplex(y0, 0.05)})
        calls = []

        def counted(y, f=f, calls=calls):
            calls.append(y.copy())
            return f(y)

        x, fun = _run_generator(_nelder_mead(_simplex(y0, 0.05), **opts), counted)
        assert np.array_equal(x, ref.x) and fun == ref.fun and len(calls) == ref.nfev


@pytest.mark.parametrize("maxiter", [1, 2, 7, 60])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_differential_evolution_is_scipys_bit_for_bit(maxiter, dim):
    from scipy.optimize import differential_evolution

    from wheelslip.tune.acquisition import _differential_evolution

    for seed in range(4):
        c = np.random.default_rng(seed).uniform(-1.2, 1.2, dim)

        def f(P, c=c):  # rows in, values out; flat regions make ties (accepted, <=)
            return np.round(np.sum(np.abs(P - c) ** 1.5, axis=1) + 0.2 * np.sin(7 * P).sum(1), 2)

        ref = differential_evolution(lambda Z: f(Z.T), bounds=[(-1.0, 1.0)] * dim,
                                     maxiter=maxiter, popsize=15, tol=1e-8,
                                     rng=np.random.default_rng(seed), polish=False,
                                     vectorized=True, updating="deferred")
        rng = np.random.default_rng(seed)
        x = _differential_evolution(f, dim, rng, maxiter=maxiter, popsize=15, tol=1e-8)
        assert np.array_equal(x, ref.x)
        # the generator is left where scipy leaves it
        ref_rng = np.random.default_rng(seed)
        differential_evolution(lambda Z: f(Z.T), bounds=[(-1.0, 1.0)] * dim, maxiter=maxiter,
                               popsize=15, tol=1e-8, rng=ref_rng, polish=False,
                               vectorized=True, updating="deferred")
        assert rng.uniform() == ref_rng.uniform()


def test_label_interpolant_matches_the_plain_formula_bit_for_bit():
    # the formula written out once, as the shared-weights version must reproduce it
    def plain(d2, labels):
        hit = d2 < 1e-12
        safe = np.where(hit, 1.0, d2)
        w = np.exp(-safe) / safe
        sw = w.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            val = np.where(sw > 0.0, np.einsum("ij,j->i", w, labels) / np.where(sw > 0, sw, 1.0),
                           labels[np.argmin(d2, axis=1)])
        return np.where(hit.any(axis=1), labels[hit.argmax(axis=1)], val)

    rng = np.random.default_rng(0)
    S = rng.uniform(-1, 1, (30, 3))
    y = (rng.uniform(size=30) < 0.5).astype(float)
    for P in (rng.uniform(-1, 1, (50, 3)), np.vstack([S[:5], rng.uniform(-1, 1, (5, 3))]),
              np.vstack([rng.uniform(-1, 1, (3, 3)), [[40.0, 0.0, 0.0]], S[7:8]])):
        d2 = sq_distances(P, S)
        assert np.array_equal(interpolate_labels(d2, y), plain(d2, y))
