"""Search box, scaling to [-1, 1], integer rounding and the Latin-hypercube initial design.

C-GLISp works in scaled variables ``s = (x - d0) / dd`` with ``d0 = (ub + lb) / 2`` and
``dd = (ub - lb) / 2``, so every variable lives in [-1, 1]. Integer variables are rounded in user
units (``x`` becomes an exact integer) and mapped back, so a scaled point is always the image of
a point the user can actually run. Log-scaled variables are scaled in ``log(x)`` (positive
bounds) and rounded to 12 significant digits, so the round trip through user units is exact.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
from scipy.stats import qmc

from wheelslip.errors import TunerError


class Box:
    """Bounds ``lower <= x <= upper`` with an optional set of integer variables.

    Parameters
    ----------
    lower, upper : array_like, shape (n,)
        Finite bounds in user units; ``lower < upper`` component-wise. Integer variables need
        integral bounds.
    integer : iterable of int
        Indices of the variables restricted to integer values.
    log : iterable of int
        Indices of the variables scaled logarithmically (positive bounds).
    """

    def __init__(self, lower, upper, integer: Iterable[int] = (), log: Iterable[int] = ()) -> None:
        lb = np.atleast_1d(np.asarray(lower, dtype=float))
        ub = np.atleast_1d(np.asarray(upper, dtype=float))
        if lb.ndim != 1 or ub.ndim != 1 or lb.shape != ub.shape or lb.size == 0:
            raise TunerError(
                f"lower/upper: expected two 1-D arrays of the same non-zero length, "
                f"received shapes {lb.shape} and {ub.shape}"
            )
        if not (np.all(np.isfinite(lb)) and np.all(np.isfinite(ub))):
            raise TunerError(f"lower/upper: expected finite bounds, received {lb} and {ub}")
        bad = np.flatnonzero(lb >= ub)
        if bad.size:
            i = int(bad[0])
            raise TunerError(
                f"bounds[{i}]: expected lower < upper, received lower={lb[i]:g} upper={ub[i]:g}"
            )
        mask = np.zeros(lb.size, dtype=bool)
        for k in integer:
            if isinstance(k, bool) or not isinstance(k, int | np.integer):
                raise TunerError(f"integer: expected variable indices (int), received {k!r}")
            if not 0 <= int(k) < lb.size:
                raise TunerError(
                    f"integer: expected indices in [0, {lb.size - 1}], received {int(k)}"
                )
            if lb[k] != np.round(lb[k]) or ub[k] != np.round(ub[k]):
                raise TunerError(
                    f"bounds[{int(k)}]: integer variable needs integral bounds, "
                    f"received lower={lb[k]:g} upper={ub[k]:g}"
                )
            mask[int(k)] = True
        logmask = np.zeros(lb.size, dtype=bool)
        for k in log:
            if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 0 <= k < lb.size:
                raise TunerError(f"log: expected variable indices in [0, {lb.size - 1}], "
                                 f"received {k!r}")
            if lb[k] <= 0.0:
                raise TunerError(f"bounds[{int(k)}]: a log-scaled variable needs lower > 0, "
                                 f"received lower={lb[k]:g}")
            logmask[int(k)] = True
        self.lower = lb
        self.upper = ub
        self.integer = mask
        self.log = logmask
        tl, tu = np.where(logmask, np.log(np.where(logmask, lb, 1.0)), lb), np.where(
            logmask, np.log(np.where(logmask, ub, 1.0)), ub)
        self.center = (tu + tl) / 2.0
        self.half = (tu - tl) / 2.0

    @property
    def dim(self) -> int:
        """Number of variables."""
        return self.lower.size

    def to_unit(self, x: np.ndarray) -> np.ndarray:
        """User units -> scaled [-1, 1] (works row-wise on arrays of points)."""
        x = np.asarray(x, dtype=float)
        if self.log.any():
            x = x.copy()
            x[..., self.log] = np.log(x[..., self.log])
            s = (x - self.center) / self.half
            s[..., self.log] = np.clip(s[..., self.log], -1.0, 1.0)  # log(exp(.)) rounding
            return s
        return (x - self.center) / self.half

    def from_unit(self, s: np.ndarray) -> np.ndarray:
        """Scaled -> user units, clipped to the box and with integer variables rounded."""
        x = np.asarray(s, dtype=float) * self.half + self.center
        if self.log.any():
            x[..., self.log] = _significant(np.exp(x[..., self.log]))
        x = np.clip(x, self.lower, self.upper)
        if self.integer.any():
            x[..., self.integer] = np.round(x[..., self.integer])
        return x

    def project(self, s: np.ndarray) -> np.ndarray:
        """Nearest scaled point the user can run: round trip through user units."""
        return self.to_unit(self.from_unit(s))


def _significant(v: np.ndarray) -> np.ndarray:
    """``v`` rounded to 12 significant digits (idempotent: the same decimal, the same float)."""
    return np.vectorize(lambda a: float(f"{a:.12g}"), otypes=[float])(v)


def latin_hypercube(box: Box, n: int, rng: np.random.Generator) -> np.ndarray:
    """Initial design of ``n`` points in scaled units (rows), projected onto the integer grid.

    Uses scipy's scrambled Latin hypercube optimised for centred discrepancy (the reference code
    uses pyDOE's maximin LHS; both are space-filling LHS designs). A design drawn before in this
    process from the same generator state is not drawn again (:func:`_unit_design`).
    """
    return box.project(2.0 * _unit_design(box.dim, n, rng) - 1.0)


#: The designs drawn in this process: (dimension, points, the generator's state) -> (the design
#: in the unit cube, the generator's state after drawing it).
_DESIGNS: dict[tuple[int, int, str], tuple[np.ndarray, Any]] = {}


def _unit_design(dim: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """scipy's optimised Latin hypercube of ``n`` points in ``[0, 1)^dim`` drawn with ``rng``,
    remembered by the generator's state (``rng`` is left where the draw leaves it, as if drawn
    again). A session and its replays, resumes and speculative copies start from the same seed,
    and the optimisation is slow where the design is small: scipy's random-cd stops after 100
    perturbations without improvement or 10 000 in all, and a 2 x 6 design keeps finding
    improvements of a few ulps (0.01-1.0 s by the seed, against 0.05 s at 3 x 13)."""
    key = (dim, n, repr(rng.bit_generator.state))
    hit = _DESIGNS.get(key)
    if hit is None:
        unit = qmc.LatinHypercube(d=dim, optimization="random-cd", rng=rng).random(n)
        hit = _DESIGNS[key] = (unit, rng.bit_generator.state)
    else:
        rng.bit_generator.state = hit[1]
    return hit[0].copy()
