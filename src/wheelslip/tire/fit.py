"""Fit a tire's Magic Formula coefficients to measured forces: ``wheelslip tire fit``.

The usual staged procedure (Pacejka, *Tire and Vehicle Dynamics* 3rd ed. sect. 4.3.3): the
pure-slip coefficients first, each on its own data, then the combined-slip weighting functions
with the pure-slip curves held:

1. ``fx0``: Fx of the points with alpha = 0 (|alpha| <= ``PURE_TOL``): PCX1, PDX*, PEX*, PKX*,
   PHX*, PVX* (MF 6.x: PPX1-4);
2. ``fy0``: Fy of the points with kappa = 0: PCY1, PDY*, PEY*, PKY*, PHY*, PVY* (MF 5.2: PHY3;
   MF 6.x: PKY4-7, PPY1-5);
3. ``fx``: Fx of the points with a slip angle: RBX1-2, RCX1, REX1-2, RHX1 (MF 6.x: RBX3);
4. ``fy``: Fy of the points with a longitudinal slip: RBY1-3, RCY1, REY1-2, RHY1-2, RVY1-6
   (MF 6.x: RBY4);
5. ``fxall``: Fx of every point, the coefficients of stages 1 and 3 together. The optimal slip
   (the peak's position, what a slip controller lives on) is decided by a few points near a
   flat peak; stage 1 sees only the sweeps at alpha = 0, while the sweeps at small slip angles
   carry the same curve (Fx = Gxa Fx0). On the MF 6.1 sample's rig data with 2 % noise
   (four loads 0.5-2 FNOMIN, 51 slips at 7 slip angles) this stage brought the spread of the
   fitted optimum over noise seeds from up to 0.5 pp to below 0.1 pp (measured from the true
   tire as the start, 4 seeds).

Only coefficients the data can determine are fitted: load-dependence terms need two load levels
(PEX3 three), camber terms a camber sweep, pressure terms two pressures (the quadratic ones PPX2,
PPX4, PPY4 three; MF 6.x); the others keep the start tire's values and are listed, with the
reason, in :attr:`FitResult.undetermined`. The version fitted is the start tire's, or the one
asked for: :func:`as_version` carries a tire over to MF 5.2 or MF 6.1. Each stage is one
:func:`scipy.optimize.least_squares` problem (trust region reflective, 2-point Jacobian,
residuals ``(F_model - F_measured) / FNOMIN``); the model is the numba kernel
(:func:`~wheelslip.tire.kernel.combined_forces_array`). Before stages 1 and 2 the peak friction
(PDX1, PDY1) and the slip stiffnesses (PKX1, PKY1) of the start tire are rescaled to the data
(ratio of measured to modelled peak and initial slope), so that a start tire far from the
measured one still converges; combined-slip coefficients that are 0 (a stationary point: no
interaction) are seeded with typical values (``_SEEDS``). A stage never returns a worse RMS than
its start. Each stage ends with a robust pass (``loss="soft_l1"``, ``f_scale`` three robust
standard deviations of the residuals, 1.4826 x their median absolute deviation) from the
least-squares solution (twice, sigma re-estimated), so that a few outliers do not pull the
curves.

The longitudinal stages (``fx0``, ``fx``, ``fxall``) go on from the plain least-squares
solution in two ways, both judged by the data cost alone: each load level (x pressure level) is
weighted by the inverse of its own noise, the robust sigma of its residuals (``_level_weights``:
a rig's force noise grows with the load, and equal weights let the noisiest level decide as much
as the quietest), and the slip stiffness' load dependence (PKX2, PKX3) gets three more starts
(``_kx_starts``), the one with the lowest weighted cost kept: with four tested loads two pairs
of opposite signs fit the tested loads alike and differ between them, up to 0.4 pp in the
optimal slip; then the curvature's driving/braking asymmetry PEX4 gets three more starts
(``_ex_starts``): ``Ex = e (1 - PEX4 sgn kappa)`` is bilinear, and a fit can end on the wrong
side of PEX4 = 1 with the braking side and the load terms lost, 0.7 pp off in the optimal slip.
All starts are judged by the robust cost (the squares prefer a start that follows gross errors;
docs/tire.md has the measurements).
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import OptimizeResult, least_squares

from ..errors import MeasurementError
from . import coefficients as C
from .kernel import combined_forces_batch
from .magic_formula import MagicFormula52
from .measured import Measurements

#: |alpha| (rad) and |kappa| (-) at or below which a point counts as pure slip.
PURE_TOL = 1e-3
#: Loads within this fraction of FNOMIN are one load level.
LOAD_LEVEL_TOL = 0.02

# Coefficient groups: (name, needs), needs one of "", "load", "load2", "camber", "pressure",
# "pressure2" (a quadratic term needs three levels: with two, it trades off against the scale).
_FX0 = (
    ("PCX1", ""), ("PDX1", ""), ("PDX2", "load"), ("PDX3", "camber"), ("PEX1", ""),
    ("PEX2", "load"), ("PEX3", "load2"), ("PEX4", ""), ("PKX1", ""), ("PKX2", "load"),
    ("PKX3", "load"), ("PHX1", ""), ("PHX2", "load"), ("PVX1", ""), ("PVX2", "load"),
    ("PPX1", "pressure"), ("PPX2", "pressure2"), ("PPX3", "pressure"), ("PPX4", "pressure2"),
)
_FY0 = (
    ("PCY1", ""), ("PDY1", ""), ("PDY2", "load"), ("PDY3", "camber"), ("PEY1", ""),
    ("PEY2", "load"), ("PEY3", ""), ("PEY4", "camber"), ("PEY5", "camber"), ("PKY1", ""),
    ("PKY2", "load"), ("PKY3", "camber"), ("PKY4", ""), ("PKY5", "camber"), ("PKY6", "camber"),
    ("PKY7", "camber"), ("PHY1", ""), ("PHY2", "load"), ("PHY3", "camber"), ("PVY1", ""),
    ("PVY2", "load"), ("PVY3", "camber"), ("PVY4", "camber"), ("PPY1", "pressure"),
    ("PPY2", "pressure"), ("PPY3", "pressure"), ("PPY4", "pressure2"), ("PPY5", "pressure"),
)
_FX = (
    ("RBX1", ""), ("RBX2", ""), ("RBX3", "camber"), ("RCX1", ""), ("REX1", ""),
    ("REX2", "load"), ("RHX1", ""),
)
_FY = (
    ("RBY1", ""), ("RBY2", ""), ("RBY3", ""), ("RBY4", "camber"), ("RCY1", ""), ("REY1", ""),
    ("REY2", "load"), ("RHY1", ""), ("RHY2", "load"), ("RVY1", ""), ("RVY2", "load"),
    ("RVY3", "camber"), ("RVY4", ""), ("RVY5", ""), ("RVY6", ""),
)
#: Seeds for combined-slip coefficients that are 0 in the start tire: at 0 the weighting
#: functions (and the kappa-induced side force) do not depend on their other coefficients, a
#: stationary point the fit cannot leave. Typical MF-Tyre values; RVY5/RVY6 leave SVyk = 0 as
#: long as RVY1-3 are 0, RBX1/RBY1/RCX1/RCY1 start a moderate combined-slip reduction.
_SEEDS = {
    "fx": {"RBX1": 10.0, "RCX1": 1.0},
    "fy": {"RBY1": 10.0, "RCY1": 1.0, "RVY5": 1.9, "RVY6": 10.0},
}
#: The stages, in their usual order (module docstring).
STAGES = ("fx0", "fy0", "fx", "fy", "fxall")
#: Distinct slip values (kappa at alpha = 0, alpha at kappa = 0) that make a slip sweep.
MIN_SWEEP = 5
#: Why a coefficient group cannot be determined, by its need.
_WHY = {
    "load": "one load only", "load2": "fewer than 3 loads", "camber": "no camber sweep",
    "pressure": "one pressure only", "pressure2": "fewer than 3 pressures",
}
#: Shape factors C must stay positive (and sensible): bounds (lower, upper).
_BOUNDS = {"PCX1": (0.1, 3.0), "PCY1": (0.1, 3.0), "RCX1": (0.1, 3.0), "RCY1": (0.1, 3.0)}


#: Stages of these forces weight each load level by its own noise (``_level_weights``).
WEIGHTED_FORCES = ("fx",)
#: Starts of PKX3 (the exponent of the slip stiffness' load dependence) tried besides the
#: fitted one (``_kx_starts``).
KX_STARTS: tuple[float, ...] = (-0.5, 0.0, 0.5)
#: ... with this many load levels or more (more than Kx's three load coefficients; with
#: three the starts ended in minima that fit the tested loads as well and the loads between
#: them worse: 7 against 10 of 20 noise seeds within 0.2 pp, docs/tire.md).
KX_STARTS_LOADS = 4
#: Starts of PEX4 (the driving/braking asymmetry of the longitudinal curvature) tried besides
#: the fitted one (``_ex_starts``).
EX_STARTS: tuple[float, ...] = (-1.5, 0.0, 1.5)
#: Evaluate a Jacobian's finite-difference steps in one kernel call (``least_squares``'
#: ``workers``) instead of one Python call each: the same residuals bit for bit, ~60 us of
#: Python a step less (False: scipy's own loop, kept to compare against).
BATCH_JACOBIAN = True
#: Function evaluations of each extra start at most (a start in a good basin converges in
#: fewer than 20; one that runs away is not followed further).
START_NFEV = 100


def _level_weights(r: np.ndarray, m: Measurements, tire: MagicFormula52) -> np.ndarray | None:
    """Per-point weights 1 / sigma of the point's load level (and pressure level), sigma the
    robust standard deviation (1.4826 MAD) of that level's residuals ``r``; normalised to a
    mean square of 1. None with one level only.

    A rig's force noise grows with the load (the load cell's range, the tread's vibration):
    with equal weights the noisiest level decides as much as the quietest; weighted by the
    inverse noise the fit is the maximum-likelihood one for noise that is normal within each
    level. A level of fewer than 10 points takes the pooled sigma; each sigma is kept within
    0.1-10 x the pooled one."""
    lev = level_index(m.fz, LOAD_LEVEL_TOL * tire["FNOMIN"])[0]
    pres = np.where(np.isnan(m.pressure), 0.0, m.pressure)
    levels_p = np.unique(pres)
    lev = lev * levels_p.size + np.searchsorted(levels_p, pres)
    groups = np.unique(lev)
    if groups.size < 2:
        return None
    pooled = _robust_sigma(r)
    if not pooled > 0.0:
        return None
    sig = np.full(r.size, pooled)
    for g in groups:
        s = lev == g
        if np.count_nonzero(s) >= 10:
            sg = _robust_sigma(r[s])
            sig[s] = min(max(sg, 0.1 * pooled), 10.0 * pooled)
    w = 1.0 / sig
    return w / np.sqrt(np.mean(w * w))


def _best_start(keys, x, res, p, m, col, scale, max_nfev, tick, w, starts, f_scale):
    """Solve from each start of ``starts`` (full coefficient vectors) with at most
    ``START_NFEV`` evaluations, with the robust loss if ``f_scale``; the lowest cost of all
    kept (the robust cost where the fit is robust: a start's squares can be lower because it
    follows gross errors better, measured on a rig grid with 3 % gross errors)."""
    cost = _cost(res.fun, f_scale)
    for q in starts:
        x2, _, _, res2 = _solve(keys, q, m, col, scale, min(max_nfev, START_NFEV), tick,
                                f_scale, w)
        cost2 = _cost(res2.fun, f_scale)
        if cost2 < cost:
            x, res, cost = x2, res2, cost2
    return x, res


def _robust_sigma(r: np.ndarray) -> float:
    """The robust standard deviation of ``r``: 1.4826 x its median absolute deviation."""
    return 1.4826 * float(np.median(np.abs(r - np.median(r))))


def _robust_scale(r: np.ndarray) -> float | None:
    """The robust passes' soft-l1 scale: 3 robust sigma of residuals ``r`` (None if 0)."""
    sigma = _robust_sigma(r)
    return 3.0 * sigma if sigma > 0.0 else None


def _cost(r: np.ndarray, f_scale: float | None) -> float:
    """Sum of squares of ``r``, or with ``f_scale`` scipy's soft-l1 cost (``2 f^2 (sqrt(1 +
    (r/f)^2) - 1)``, the same ranking as least_squares' robust loss)."""
    if f_scale is None:
        return float(np.sum(r * r))
    z = (r / f_scale) ** 2
    return float(np.sum(2.0 * f_scale**2 * (np.sqrt(1.0 + z) - 1.0)))


def _kx_starts(keys, x, p, m):
    """Further starts over the load dependence of the slip stiffness
    ``Kx/Fz = (PKX1 + PKX2 dfz) exp(PKX3 dfz)``.

    With four tested loads two (PKX2, PKX3) pairs of opposite signs give nearly the same Kx at
    the tested loads and different ones between them, and which one the fit ends in depends on
    the start (measured: the MF 6.1 sample's rig grid from the packaged slick, PKX2 +35
    against the truth's -27 in 9 of 24 noise seeds, up to 0.39 pp off in the optimal slip).
    Each start sets PKX3 to one of ``KX_STARTS`` and PKX2 so that Kx/Fz at the extreme tested
    load stays the fitted one (Kx at FNOMIN is PKX1's alone)."""
    i1, i2, i3 = (keys.index(k) for k in ("PKX1", "PKX2", "PKX3"))
    fz0 = p[C.FNOMIN]
    d_hi, d_lo = float(np.max(m.fz)) / fz0 - 1.0, float(np.min(m.fz)) / fz0 - 1.0
    d = d_hi if abs(d_hi) >= abs(d_lo) else d_lo
    if abs(d) < 1e-3:
        return
    a, b, c = x[i1], x[i2], x[i3]
    k_end = (a + b * d) * math.exp(c * d)

    def keep_k_end(q: np.ndarray, c_new: float) -> None:
        q[C.PKX2] = (k_end * math.exp(-c_new * d) - a) / d

    yield from _starts_over(keys, x, p, "PKX3", KX_STARTS, keep_k_end)


def _ex_starts(keys, x, p):
    """Further starts over the asymmetry of the longitudinal curvature
    ``Ex = (PEX1 + PEX2 dfz + PEX3 dfz^2)(1 - PEX4 sgn kappa)``.

    The product is bilinear, and the two sides' curvatures ``e (1 -+ PEX4)`` can be reached
    from a wrong side of PEX4 = 1, where the driving side's factor vanishes: the fit can end
    there with the braking side and the load dependence wrong (measured: the MF 5.2 sample's
    rig grid from the packaged slick, seed 12, PEX4 +1.19 against the truth's -1.7, the optimal
    slip 0.71 pp off; with the starts judged by the squares instead of the robust cost seed 0
    slid to e ~ 0, PEX4 3.4e4). Each start sets PEX4 to one of ``EX_STARTS`` and scales PEX1-3
    so that the driving side's Ex stays the fitted one."""
    c = x[keys.index("PEX4")]
    e_idx = [(C.NAMES.index(k), x[keys.index(k)]) for k in ("PEX1", "PEX2", "PEX3") if k in keys]

    def keep_driving_ex(q: np.ndarray, c_new: float) -> None:
        for i, v in e_idx:  # the driving side's e (1 - PEX4) kept
            q[i] = v * (1.0 - c) / (1.0 - c_new)

    yield from _starts_over(keys, x, p, "PEX4", EX_STARTS, keep_driving_ex)


def _starts_over(keys, x, p, key, values, adjust):
    """Start vectors: ``p`` with the fitted ``x`` (values of ``keys``), ``key`` set to each of
    ``values`` not within 0.1 of its fitted value and ``adjust(q, value)`` applied to keep what
    the start must keep."""
    idx = np.array([C.NAMES.index(k) for k in keys])
    fitted = x[keys.index(key)]
    for v in values:
        if abs(v - fitted) < 0.1:
            continue
        q = p.copy()
        q[idx] = x
        q[C.NAMES.index(key)] = v
        adjust(q, v)
        yield q


@dataclass(frozen=True)
class StageResult:
    """One fitting stage: which coefficients, on how many points, RMS before/after (N)."""

    name: str
    force: str  # "fx" or "fy"
    n_points: int
    coefficients: list[str]
    rms_before: float
    rms_after: float
    nfev: int
    seconds: float
    message: str


@dataclass(frozen=True)
class FitResult:
    """The fitted tire and what each stage did; RMS over all measured points (N)."""

    tire: MagicFormula52
    stages: list[StageResult]
    rms_fx_before: float | None
    rms_fx_after: float | None
    rms_fy_before: float | None
    rms_fy_after: float | None
    seconds: float
    skipped: list[str] = field(default_factory=list)
    #: reason ("no camber sweep", "one load only", ...) -> coefficients kept at the start values
    undetermined: dict[str, list[str]] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready summary (without the tire itself)."""
        return {
            "version": self.tire.version,
            "stages": [s.__dict__ for s in self.stages],
            "skipped": self.skipped,
            "undetermined": self.undetermined,
            "rms_fx_before": self.rms_fx_before, "rms_fx_after": self.rms_fx_after,
            "rms_fy_before": self.rms_fy_before, "rms_fy_after": self.rms_fy_after,
            "seconds": self.seconds,
        }


def level_index(x: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Levels of ``x`` (sorted values closer than ``tol`` are one level): the level of each
    point (int array) and the mean of each level, ascending."""
    if x.size == 0:
        return np.zeros(0, dtype=int), np.zeros(0)
    order = np.argsort(x, kind="stable")
    s = x[order]
    lev_sorted = np.concatenate(([0], np.cumsum(np.diff(s) > tol)))
    lev = np.empty(x.size, dtype=int)
    lev[order] = lev_sorted
    centres = np.bincount(lev, weights=x) / np.bincount(lev)
    return lev, centres


def _levels(x: np.ndarray, tol: float) -> int:
    """Number of distinct levels of ``x`` (values closer than ``tol`` are one level)."""
    return int(level_index(x, tol)[1].size)


def predict(p: np.ndarray, m: Measurements) -> tuple[np.ndarray, np.ndarray]:
    """Model Fx, Fy (N) at the measured points; one kernel call per inflation pressure."""
    fx, fy = MeasuredPoints(m).predict(p[None, :])
    return fx[0], fy[0]


class MeasuredPoints:
    """The measured points of ``m`` grouped by inflation pressure (a group's points
    contiguous, its pressure the tire's where not measured), to evaluate many parameter sets
    on (a finite-difference Jacobian's): :meth:`predict` makes one kernel call per group for
    all of them."""

    def __init__(self, m: Measurements) -> None:
        pres = m.pressure
        masks = [np.isnan(pres)] + [pres == v for v in np.unique(pres[~np.isnan(pres)])]
        self.n = len(m)
        self.groups = [(g, None if np.isnan(pres[g][0]) else float(pres[g][0]),
                        (m.fz[g], m.kappa[g], m.alpha[g], m.gamma[g], m.vx[g]))
                       for g in masks if g.any()]

    def predict(self, ps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Model Fx, Fy (N) of each row of ``ps`` (k, N) at the points: (k, n) each."""
        k = ps.shape[0]
        fx, fy = np.empty((k, self.n)), np.empty((k, self.n))
        for g, pressure, points in self.groups:
            q = ps
            if pressure is not None:
                q = ps.copy()
                q[:, C.INFLPRES] = pressure
            if len(self.groups) == 1:
                combined_forces_batch(q, *points, fx, fy)
                continue
            ox, oy = np.empty((k, points[0].size)), np.empty((k, points[0].size))
            combined_forces_batch(q, *points, ox, oy)
            fx[:, g] = ox
            fy[:, g] = oy
        return fx, fy


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a * a))) if a.size else math.nan


def _select(group, tire: MagicFormula52, m: Measurements) -> tuple[list[str], dict[str, list[str]]]:
    """Coefficients of ``group`` the data ``m`` determine, and the others by reason."""
    own = set(C.names_for(tire.fittyp))
    n_load = _levels(m.fz, LOAD_LEVEL_TOL * tire["FNOMIN"])
    n_cam = _levels(m.gamma, 1e-3)
    n_pres = _levels(np.where(np.isnan(m.pressure), tire["INFLPRES"], m.pressure), 100.0)
    ok = {"": True, "load": n_load >= 2, "load2": n_load >= 3, "camber": n_cam >= 2,
          "pressure": n_pres >= 2, "pressure2": n_pres >= 3}
    keys = [k for k, need in group if k in own and ok[need]]
    why: dict[str, list[str]] = {}
    for k, need in group:
        if k in own and not ok[need]:
            why.setdefault(_WHY[need], []).append(k)
    return keys, why


def _measured(m: Measurements, force: str) -> np.ndarray:
    """The measured ``fx`` or ``fy`` (N); an error if ``m`` has no such column."""
    meas = m.fx if force == "fx" else m.fy
    if meas is None:
        raise MeasurementError(f"{m.source}: no {force} column to fit")
    return meas


def _rescale(p: np.ndarray, m: Measurements, force: str) -> None:
    """Scale peak friction and slip stiffness of ``p`` (in place) to the measured pure curve."""
    meas = _measured(m, force)
    slip = m.kappa if force == "fx" else np.tan(m.alpha)
    d_key, k_key = (C.PDX1, C.PKX1) if force == "fx" else (C.PDY1, C.PKY1)
    mod = predict(p, m)[0 if force == "fx" else 1]
    peak_m, peak_f = np.max(np.abs(meas)), np.max(np.abs(mod))
    if peak_f > 0.0 and peak_m > 0.0:
        p[d_key] *= peak_m / peak_f
        mod = predict(p, m)[0 if force == "fx" else 1]
    small = np.abs(slip) <= 0.2 * np.max(np.abs(slip)) if slip.size else slip
    small &= np.abs(slip) <= (0.02 if force == "fx" else 0.03)
    if np.count_nonzero(small) >= 4 and np.ptp(slip[small]) > 0.0:
        s_m = np.polyfit(slip[small], meas[small], 1)[0]
        s_f = np.polyfit(slip[small], mod[small], 1)[0]
        if s_f != 0.0 and s_m / s_f > 0.0:
            p[k_key] *= s_m / s_f


def _solve(
    keys, p, m, col, scale, max_nfev, tick, f_scale: float | None = None,
    w: np.ndarray | None = None,
) -> tuple[np.ndarray, float, float, OptimizeResult]:
    """One least-squares problem over ``keys`` from ``p``: (x, rms before, rms after, result);
    with ``f_scale`` (residual units, i.e. N / FNOMIN) the robust ``soft_l1`` loss; with ``w``
    each residual multiplied by its weight (the RMS values are then of the weighted ones)."""
    idx = np.array([C.NAMES.index(k) for k in keys])
    meas = _measured(m, "fx" if col == 0 else "fy")
    points = MeasuredPoints(m)

    def residuals(xs: np.ndarray) -> np.ndarray:
        """The residuals of each row of ``xs`` (k, len(keys)): (k, n)."""
        q = np.repeat(p[None, :], xs.shape[0], axis=0)
        q[:, idx] = xs
        for _ in range(xs.shape[0]):
            tick()
        r = (points.predict(q)[col] - meas) / scale
        return r if w is None else r * w

    def residual(x):
        return residuals(x[None, :])[0]

    def jacobian_columns(fun, xs) -> list[np.ndarray]:
        """``least_squares``' map of the finite-difference steps (``workers``): every step's
        residuals in one kernel call (``fun`` is ``residual``, wrapped; bit for bit the same)."""
        return list(residuals(np.array(list(xs))))

    lo = np.array([_BOUNDS.get(k, (-np.inf, np.inf))[0] for k in keys])
    hi = np.array([_BOUNDS.get(k, (-np.inf, np.inf))[1] for k in keys])
    x0 = np.clip(p[idx], lo + 1e-9, hi - 1e-9)
    before = _rms(residual(x0)) * scale
    robust = {} if f_scale is None else {"loss": "soft_l1", "f_scale": f_scale}
    res = least_squares(residual, x0, bounds=(lo, hi), x_scale="jac", max_nfev=max_nfev,
                        method="trf", workers=jacobian_columns if BATCH_JACOBIAN else None,
                        **robust)
    return res.x, before, _rms(res.fun) * scale, res


def _stage(
    name: str, force: str, group, p: np.ndarray, tire: MagicFormula52, m: Measurements,
    progress: Callable[[float], None] | None, max_nfev: int, robust: bool = True,
) -> StageResult | None:
    """Fit the identifiable coefficients of ``group`` (in ``p``, in place) to ``m``.

    Two starts, the better result kept: (a) all coefficients from ``p``; (b) curvature
    coefficients set to 0, first only the coefficients of the nominal load, then all. From a
    start far from the data one or the other ends in a local minimum (a load term compensating
    a wrong curve shape, or E clipped at 1 where its gradient vanishes; seen on the shared
    sample files); neither is better in every case."""
    keys, _ = _select(group, tire, m)
    if not keys or len(m) < len(keys):
        return None
    col = 0 if force == "fx" else 1
    scale = tire["FNOMIN"]
    needs = dict(group)
    base = [k for k in keys if needs[k] == ""]
    count = [0]
    budget = max_nfev * (3 if 0 < len(base) < len(keys) else 1)

    def tick():
        count[0] += 1
        if progress is not None and count[0] % 25 == 0:
            progress(min(count[0] / budget, 0.99))

    t0 = time.perf_counter()
    idx = np.array([C.NAMES.index(k) for k in keys])
    x, before, after, res = _solve(keys, p, m, col, scale, max_nfev, tick)
    if 0 < len(base) < len(keys):
        q = p.copy()
        for k in keys:  # curvature 0: no clipping of E at 1, where the gradient vanishes
            if k[:3] in ("PEX", "PEY"):
                q[C.NAMES.index(k)] = 0.0
        xb, _, _, _ = _solve(base, q, m, col, scale, max_nfev, tick)
        q[[C.NAMES.index(k) for k in base]] = xb
        x2, _, after2, res2 = _solve(keys, q, m, col, scale, max_nfev, tick)
        if after2 < after:
            x, after, res = x2, after2, res2
    # the noise of each load level as its weight (from the residuals of the plain fit), then
    # the weighted fit: its cost decides from here on
    meas = _measured(m, force)
    plain_before = before
    w = _level_weights(res.fun, m, tire) if force in WEIGHTED_FORCES else None
    if w is not None:
        q = p.copy()
        q[idx] = x
        before = _rms((predict(p, m)[col] - meas) * w)
        x, _, after, res = _solve(keys, q, m, col, scale, max_nfev, tick, w=w)
    # more starts of Kx's load terms where the data can choose between them: with three load
    # levels PKX1-3 interpolate the three levels' Kx exactly, both minima fit them alike
    n_load = _levels(m.fz, LOAD_LEVEL_TOL * tire["FNOMIN"])
    starts = []
    if KX_STARTS and "PKX2" in keys and "PKX3" in keys and n_load >= KX_STARTS_LOADS:
        starts.append(lambda x: _kx_starts(keys, x, p, m))
    if EX_STARTS and "PEX4" in keys and "PEX1" in keys:
        starts.append(lambda x: _ex_starts(keys, x, p))
    f_start = _robust_scale(res.fun) if robust and starts else None
    if f_start is not None:  # the starts are judged by the robust cost: the best so far first
        q = p.copy()
        q[idx] = x
        x, _, after, res = _solve(keys, q, m, col, scale, max_nfev, tick, f_start, w)
    for group_starts in starts:  # each group from the best so far
        x, res = _best_start(keys, x, res, p, m, col, scale, max_nfev, tick, w,
                             list(group_starts(x)), f_start)
    after = _rms(res.fun) * scale
    # robust passes from the least-squares solution: soft_l1 with f_scale = 3 robust sigma of
    # the residuals, sigma re-estimated once (the first pass starts from a fit the outliers
    # pulled, whose residuals overstate sigma)
    for _ in range(2 if robust else 0):
        q = p.copy()
        q[idx] = x
        f_scale = _robust_scale(res.fun)
        if f_scale is None:
            break
        x, _, after, res = _solve(keys, q, m, col, scale, max_nfev, tick, f_scale, w)
    if after <= before:  # never return something worse than the start (by its cost)
        p[idx] = x
    after = _rms(predict(p, m)[col] - meas)  # reported: the plain RMS (N)
    before = plain_before
    return StageResult(
        name=name, force=force, n_points=len(m), coefficients=keys, rms_before=before,
        rms_after=after, nfev=count[0], seconds=time.perf_counter() - t0,
        message=str(res.message),
    )


@contextlib.contextmanager
def _one_blas_thread() -> Iterator[None]:
    """Run OpenBLAS single-threaded for the block (then restore). The fit's matrices are small
    (points x ~15), and on a loaded 2-core machine OpenBLAS threads made the trust-region steps
    8x slower (fy stage 56 s instead of 7 s, measured). Linux and OpenBLAS only; else a no-op."""
    saved = []
    try:
        with open("/proc/self/maps", encoding="ascii", errors="replace") as fh:
            libs = {line.split()[-1] for line in fh if "openblas" in line.lower()}
    except OSError:
        libs = set()
    for path in sorted(libs):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for pre, suf in (("", ""), ("scipy_", "64_"), ("scipy_", "")):
            get = getattr(lib, f"{pre}openblas_get_num_threads{suf}", None)
            put = getattr(lib, f"{pre}openblas_set_num_threads{suf}", None)
            if get is not None and put is not None:
                saved.append((put, int(get())))
                put(1)
                break
    try:
        yield
    finally:
        for put, n in saved:
            put(n)


@_one_blas_thread()  # a ContextDecorator: a fresh context per call
def fit_tire(
    start: MagicFormula52,
    data: Measurements,
    stages: Sequence[str] = ("fx0", "fy0", "fx", "fy", "fxall"),
    rescale: bool = True,
    max_nfev: int = 2000,
    progress: Callable[[str, float], None] | None = None,
    robust: bool = True,
) -> FitResult:
    """Fit ``start``'s coefficients (its version) to ``data``; see the module docstring.

    Parameters
    ----------
    start : MagicFormula52 or MagicFormula61
        Start values and every coefficient that is not fitted (the version of the result).
    data : Measurements
        Measured points (:func:`~wheelslip.tire.measured.read_measurements`).
    stages : sequence of str
        Stages to run, in order, among ``fx0``, ``fy0``, ``fx``, ``fy``, ``fxall``.
    rescale : bool
        Rescale peak friction and slip stiffness of the start tire to the data first.
    max_nfev : int
        Function evaluations per stage at most.
    progress : callable
        Called with (stage name, fraction of that stage done).
    robust : bool
        End each stage with the robust (soft_l1) pass; False: plain least squares.

    Raises
    ------
    MeasurementError
        Pressures in the data of an MF 5.2 tire, an unknown stage, no slip sweep (fewer than
        ``MIN_SWEEP`` kappa values at alpha = 0 and alpha values at kappa = 0), or no stage
        with data.
    """
    t_start = time.perf_counter()
    unknown = [s for s in stages if s not in STAGES]
    if unknown:
        raise MeasurementError(
            f"stages: unknown stage {unknown[0]!r}, expected {', '.join(STAGES)}"
        )
    if start.version == "5.2" and not np.all(np.isnan(data.pressure)):
        raise MeasurementError(
            f"{data.source}: column 'pressure': the fit is MF 5.2 (start tire {start.name!r} as "
            "MF 5.2), which has no inflation pressure; fit MF 6.1 (fittyp 61) or the points of "
            "one pressure without the column (wheelslip tire fit --fittyp 52 does that)"
        )
    p = np.array(start.packed, dtype=float)
    pure_x = np.abs(data.alpha) <= PURE_TOL
    pure_y = np.abs(data.kappa) <= PURE_TOL
    # combined Fx: every point with a slip angle (Fx = Gxa Fx0, also at kappa = 0); combined
    # Fy: every point with a slip (Fy = Gyk Fy0 + SVyk, also at alpha = 0)
    plan = {
        "fx0": ("fx", _FX0, pure_x), "fy0": ("fy", _FY0, pure_y),
        "fx": ("fx", _FX, ~pure_x), "fy": ("fy", _FY, ~pure_y),
        "fxall": ("fx", _FX0 + _FX, np.ones(len(data), dtype=bool)),
    }
    _check_sweeps(data, pure_x, pure_y)
    fx0, fy0 = predict(p, data)
    results, skipped = [], []
    undetermined: dict[str, list[str]] = {}

    def note(reason: str, keys) -> None:
        own = set(C.names_for(start.fittyp))
        have = undetermined.setdefault(reason, [])
        have.extend(k for k in keys if k in own and k not in have)

    for name in stages:
        force, group, mask = plan[name]
        meas = data.fx if force == "fx" else data.fy
        sub = data.subset(mask)
        slip = sub.kappa if force == "fx" else sub.alpha
        if name in ("fx0", "fy0") and meas is not None and _levels(slip, 1e-4) < MIN_SWEEP:
            sub = data.subset(np.zeros(len(data), dtype=bool))  # no sweep: nothing to fit
        if meas is None or len(sub) == 0:
            what = (
                "no "
                + ("kappa sweep at alpha = 0" if force == "fx" else "alpha sweep at kappa = 0")
                if name.endswith("0")
                else "no combined-slip points"
            )
            reason = f"{what} with {force}" if meas is not None else f"no {force} column"
            skipped.append(f"{name}: {reason}")
            note(reason, [k for k, _ in group])
            continue
        if rescale and name in ("fx0", "fy0"):
            _rescale(p, sub, force)
        for key, seed in _SEEDS.get(name, {}).items():
            if p[C.NAMES.index(key)] == 0.0:
                p[C.NAMES.index(key)] = seed

        def cb(frac, name=name):
            if progress is not None:
                progress(name, frac)

        r = _stage(name, force, group, p, start, sub, cb, max_nfev, robust)
        if r is None:
            skipped.append(f"{name}: fewer points than coefficients")
            note(f"{name}: fewer points than coefficients", [k for k, _ in group])
            continue
        for reason, keys in _select(group, start, sub)[1].items():
            note(reason, keys)
        results.append(r)
        cb(1.0)
    if not results:
        raise MeasurementError(f"{data.source}: nothing to fit: " + "; ".join(skipped))
    tire = start.with_coefficients(**{k: float(p[i]) for i, k in enumerate(C.NAMES)})
    fx1, fy1 = predict(tire.packed, data)

    def rms_of(model, meas):
        return None if meas is None else _rms(model - meas)

    return FitResult(
        tire=tire, stages=results, rms_fx_before=rms_of(fx0, data.fx),
        rms_fx_after=rms_of(fx1, data.fx), rms_fy_before=rms_of(fy0, data.fy),
        rms_fy_after=rms_of(fy1, data.fy), seconds=time.perf_counter() - t_start,
        skipped=skipped, undetermined=undetermined,
    )


def _check_sweeps(data: Measurements, pure_x: np.ndarray, pure_y: np.ndarray) -> None:
    """Refuse data without any slip sweep (one line naming the columns)."""
    n_k = _levels(data.kappa[pure_x], 1e-4) if data.fx is not None else 0
    n_a = _levels(data.alpha[pure_y], 1e-4) if data.fy is not None else 0
    if n_k < MIN_SWEEP and n_a < MIN_SWEEP:
        raise MeasurementError(
            f"{data.source}: no slip sweep: expected at least {MIN_SWEEP} distinct 'kappa' values "
            f"at alpha = 0 (with fx) or 'alpha' values at kappa = 0 (with fy), got {n_k} and {n_a}"
        )


def as_version(tire: MagicFormula52, fittyp: int) -> MagicFormula52:
    """``tire`` as Magic Formula FITTYP ``fittyp`` (52 or 6/21: MF 5.2; 61/62: MF 6.1/6.2).

    The coefficients both versions share are kept, the other version's take their neutral
    defaults (MF 6.x: no pressure, camber-stiffness or PKY5 terms, PKY4 = 2 as in MF 5.2;
    MF 5.2: PHY3 = 0, LGAX = LGAY = 1). MF 5.2 to 6.x also needs NOMPRES (2.2e5 Pa, operating
    pressure the same: pressure terms inactive) and the carcass stiffnesses, set so that the
    relaxation lengths at FNOMIN stay those of the MF 5.2 tire (Cx = Kx / sigma_kappa,
    Cy = |Ky| / sigma_alpha). The dimensions and ranges (WIDTH, RIM_RADIUS, FZMIN, ...) are
    carried over, the .tir layout (comments, other sections) is not.
    """
    from .magic_formula import MF6_FITTYP, SUPPORTED_FITTYP
    from .mf61 import MagicFormula61

    target = 6 if fittyp == 52 else int(fittyp)
    if target not in (*SUPPORTED_FITTYP, *MF6_FITTYP):
        raise MeasurementError(f"--fittyp: expected 52 or 61 (or 6, 21, 62), got {fittyp!r}")
    if (target in MF6_FITTYP) == (tire.fittyp in MF6_FITTYP):
        return tire if target == tire.fittyp else tire.with_coefficients(FITTYP=float(target))
    from .tir_io import EXTRA_SECTION

    shared = set(C.names_for(target)) & set(C.names_for(tire.fittyp))
    coef: dict = {k: tire[k] for k in C.NAMES if k in shared}
    # dimensions and ranges (not pressures: MF 5.2 has none) are the same tire's
    coef.update({k: v for k, v in tire.extra.items()
                 if (k in EXTRA_SECTION or k == "RIM_WIDTH") and not k.startswith("PRES")})
    coef["FITTYP"] = float(target)
    if target in MF6_FITTYP:
        fz0 = tire["FNOMIN"]
        sk, sa = tire.relaxation_lengths(fz0)
        coef["NOMPRES"] = coef["INFLPRES"] = 2.2e5
        coef["LONGITUDINAL_STIFFNESS"] = float(tire.slip_stiffness(fz0)) / float(sk)
        coef["LATERAL_STIFFNESS"] = abs(float(tire.cornering_stiffness(fz0))) / float(sa)
        return MagicFormula61(coef, name=tire.name, _warn=False)
    return MagicFormula52(coef, name=tire.name, _warn=False)
