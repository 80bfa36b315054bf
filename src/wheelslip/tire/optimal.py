"""True optimal slip of a tire: the slip that maximises |Fx| (ground truth for the ESC tests)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ConfigError
from ..slip import iso_to_driving
from .kernel import apply_road_friction_entry, combined_forces_array
from .magic_formula import MagicFormula52

#: Search range of |kappa_iso| (-): a grid brackets the peak, a golden-section search refines it.
KAPPA_MAX = 1.0
_N_GRID = 201
_XATOL = 1e-9  #: width of the final bracket (-)
_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def _fx(p, fz, kappa, alpha, gamma, vx) -> np.ndarray:
    """Combined-slip Fx (N) of equal-length 1-D arrays, one kernel call."""
    fx = np.empty(fz.shape)
    combined_forces_array(p, fz, kappa, alpha, gamma, vx, fx, np.empty(fz.shape))
    return fx


def _peak(p, sign, grid, fz, alpha, gamma, vx) -> tuple[np.ndarray, np.ndarray]:
    """``(kappa_iso, fx)`` at the peak of ``sign * Fx`` over ``sign * grid``, every point at once.

    The grid's best point and its neighbours bracket the peak; a golden-section search, run on
    all points together (one kernel call per step instead of one scipy search per point: the
    sweep's metrics spent 80 % of a run here), shrinks each bracket to ``_XATOL``."""
    n, m = fz.size, grid.size
    rep = [np.repeat(x, m) for x in (fz, alpha, gamma, vx)]
    vals = sign * _fx(p, rep[0], sign * np.tile(grid, n), *rep[1:]).reshape(n, m)
    i = np.argmax(vals, axis=1)
    best_k, best_f = grid[i], vals[np.arange(n), i]
    lo, hi = grid[np.maximum(i - 1, 0)], grid[np.minimum(i + 1, m - 1)]
    c = hi - _GOLDEN * (hi - lo)
    d = lo + _GOLDEN * (hi - lo)
    fc = sign * _fx(p, fz, sign * c, alpha, gamma, vx)
    fd = sign * _fx(p, fz, sign * d, alpha, gamma, vx)
    steps = int(np.ceil(np.log(_XATOL / (2.0 * KAPPA_MAX / (m - 1))) / np.log(_GOLDEN)))
    for _ in range(max(steps, 0)):
        left = fc > fd  # the peak lies in [lo, d]
        hi = np.where(left, d, hi)
        lo = np.where(left, lo, c)
        new = np.where(left, hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo))
        fnew = sign * _fx(p, fz, sign * new, alpha, gamma, vx)
        c, d, fc, fd = (np.where(left, new, d), np.where(left, c, new),
                        np.where(left, fnew, fd), np.where(left, fc, fnew))
    k = 0.5 * (lo + hi)
    f = sign * _fx(p, fz, sign * k, alpha, gamma, vx)
    better = f >= best_f
    return sign * np.where(better, k, best_k), sign * np.where(better, f, best_f)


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
    flat = [a.ravel() for a in (fz, mu, alpha, gamma, vx)]
    k_flat = np.empty(fz.size)
    f_flat = np.empty(fz.size)
    for mu_v in np.unique(flat[1]):  # one coefficient set per road friction
        sel = np.flatnonzero(flat[1] == mu_v)
        p = base.copy()
        apply_road_friction_entry(p, base, mu_v)
        load, a_s, g_s, v_s = (flat[j][sel] for j in (0, 2, 3, 4))
        k_flat[sel], f_flat[sel] = _peak(p, sign, grid, load, a_s, g_s, v_s)
    k_opt = k_flat.reshape(fz.shape)
    f_opt = f_flat.reshape(fz.shape)
    kappa_paper = iso_to_driving(k_opt) if not braking else k_opt.copy()
    return OptimalSlip(kappa_iso=k_opt, kappa_paper=np.asarray(kappa_paper), fx_peak=f_opt)
