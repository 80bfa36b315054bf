"""The vectorised optimal-slip search against a per-point scipy search of the same force."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from wheelslip.tire import load_default, optimal_slip
from wheelslip.tire.coefficients import LMUX, LMUY
from wheelslip.tire.kernel import combined_forces


def _scipy_peak(tire, fz, mu, alpha, braking):
    """Peak of sign * Fx by a dense scan and scipy's bounded Brent search, one point."""
    sign = -1.0 if braking else 1.0
    p = tire.packed.copy()
    p[LMUX] *= mu
    p[LMUY] *= mu

    def neg(k):
        return -sign * combined_forces(p, fz, sign * k, alpha, 0.0, 20.0)[0]

    grid = np.linspace(0.0, 1.0, 2001)
    i = int(np.argmin([neg(k) for k in grid]))
    res = minimize_scalar(neg, bounds=(grid[max(i - 1, 0)], grid[min(i + 1, 2000)]),
                          method="bounded", options={"xatol": 1e-11})
    return sign * res.x, -sign * res.fun


@pytest.mark.parametrize("braking", [False, True])
def test_equals_a_per_point_search(rich_tire, braking):
    fz = np.array([800.0, 2500.0, 4000.0, 6500.0, 9000.0, 4000.0])
    mu = np.array([1.0, 0.6, 0.6, 0.4, 1.2, 0.2])
    alpha = np.array([0.0, 0.0, 0.05, -0.08, 0.02, 0.0])
    for tire in (load_default(), rich_tire):
        got = optimal_slip(tire, fz, mu=mu, alpha=alpha, braking=braking)
        for j in range(fz.size):
            k, f = _scipy_peak(tire, fz[j], mu[j], alpha[j], braking)
            assert got.kappa_iso[j] == pytest.approx(k, abs=2e-8)
            assert got.fx_peak[j] == pytest.approx(f, rel=1e-12, abs=1e-9)
            assert abs(got.fx_peak[j]) > 0.0


def test_shape_follows_the_broadcast_inputs():
    got = optimal_slip(load_default(), np.full((2, 3), 4000.0), mu=np.array([0.4, 0.6, 1.0]))
    assert got.kappa_iso.shape == got.fx_peak.shape == got.kappa_paper.shape == (2, 3)
    assert np.all(np.diff(got.fx_peak[0]) > 0)  # more friction, more peak force
    assert np.array_equal(got.kappa_iso[0], got.kappa_iso[1])
