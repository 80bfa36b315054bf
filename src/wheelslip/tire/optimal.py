"""True optimal slip of a tire: the slip that maximises |Fx| (ground truth for the ESC tests)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import minimize_scalar

from ..errors import ConfigError
from ..slip import iso_to_driving
from .kernel import apply_road_friction, combined_forces
from .magic_formula import MagicFormula52

#: Search range of |kappa_iso| (-): the grid that brackets the peak, then a bounded Brent search.
KAPPA_MAX = 1.0
_N_GRID = 201


@dataclass(frozen=True)
class OptimalSlip:
    """Optimal slip and peak force, arrays of the broadcast input shape.

    Attributes
    ----------
    kappa_iso : ndarray
        ISO slip ``(omega Re - vx)/|vx|`` at the peak (-), negative when braking.
    kappa_paper : ndarray
        The paper's slip: driving ``vs/(omega r)`` (positive), braking ``vs/vx`` (negative).
    fx_peak : ndarray
        Longitudinal force at the peak (N), negative when braking.
    """

    kappa_iso: np.ndarray
    kappa_paper: np.ndarray
    fx_peak: np.ndarray


def optimal_slip(
    tire: MagicFormula52,
    fz: ArrayLike,
    mu: ArrayLike = 1.0,
    alpha: ArrayLike = 0.0,
    gamma: ArrayLike = 0.0,
    vx: ArrayLike = 20.0,
    braking: bool = False,
) -> OptimalSlip:
    """Slip of peak longitudinal force for any load, road friction and slip angle.

    Road friction ``mu`` multiplies the tire's LMUX and LMUY (as the vehicle does). The combined
    force ``Fx(kappa, alpha)`` is maximised (driving) or minimised (braking) over
    ``0 <= |kappa| <= KAPPA_MAX``: a 201-point grid brackets the peak, then
    ``scipy.optimize.minimize_scalar(method="bounded")`` refines it to ``xatol = 1e-9``.

    Parameters
    ----------
    tire : MagicFormula52
    fz : array_like
        Vertical load (N), > 0.
    mu : array_like
        Road friction factor (-), >= 0.
    alpha, gamma : array_like
        Slip angle and camber (rad).
    vx : array_like
        Speed (m/s).
    braking : bool
        Search negative slip (braking) instead of positive (driving).
    """
    fz, mu, alpha, gamma, vx = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (fz, mu, alpha, gamma, vx))
    )
    if np.any(~(fz > 0)):
        raise ConfigError(f"optimal_slip: fz: expected > 0 N, got {fz[~(fz > 0)].flat[0]!r}")
    if np.any(~(mu >= 0)):
        raise ConfigError(f"optimal_slip: mu: expected >= 0, got {mu[~(mu >= 0)].flat[0]!r}")
    base = tire.packed

    sign = -1.0 if braking else 1.0
    grid = np.linspace(0.0, KAPPA_MAX, _N_GRID)
    k_opt = np.empty(fz.shape)
    f_opt = np.empty(fz.shape)
    for idx in np.ndindex(fz.shape):
        p = base.copy()
        apply_road_friction(p, base, mu[idx])
        args = (fz[idx], alpha[idx], gamma[idx], vx[idx])

        def neg(k, p=p, args=args):
            return -sign * combined_forces(p, args[0], sign * k, args[1], args[2], args[3])[0]

        vals = np.array([neg(k) for k in grid])
        i = int(np.argmin(vals))
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, _N_GRID - 1)]
        res = minimize_scalar(
            neg, bounds=(lo, hi), method="bounded", options={"xatol": 1e-9, "maxiter": 500}
        )
        k, fval = (res.x, res.fun) if res.fun <= vals[i] else (grid[i], vals[i])
        k_opt[idx] = sign * k
        f_opt[idx] = -sign * fval
    kappa_paper = iso_to_driving(k_opt) if not braking else k_opt.copy()
    return OptimalSlip(kappa_iso=k_opt, kappa_paper=np.asarray(kappa_paper), fx_peak=f_opt)
