"""Road: friction level left and right as a function of time and/or travelled distance, and grade.

The friction ``mu`` of a wheel multiplies the tire file's LMUX and LMUY at that wheel (tire file
value x mu), so ``mu = 1`` is the tire as measured.

Profile of one side (``mu_left`` or ``mu_right``; both default to ``mu``)::

    m = base
    for (t_i, mu_left_i, mu_right_i) in time_steps:        # in order
        m = m + (mu_side_i - m) * ramp((t - t_i) / time_ramp)
    for (s_i, mu_left_i, mu_right_i) in distance_steps:    # in order, after the time steps
        m = m + (mu_side_i - m) * ramp((s_wheel - s_i) / distance_ramp)

with ``ramp(z) = clip(z, 0, 1)`` (a plain step when the ramp length is 0) and ``s_wheel`` the
travelled distance of the car's CoG plus the wheel's longitudinal offset from it (a distance step
reaches the front wheels a wheelbase before the rear wheels). A passed distance step therefore
overrides the time profile.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field, field_validator

from .. import jit_cache
from ..config import StrictModel
from ..jit import njit

Step = tuple[float, float, float]


def _check_steps(v: list[Step], what: str) -> list[Step]:
    prev = -np.inf
    for i, (at, ml, mr) in enumerate(v):
        if not all(np.isfinite((at, ml, mr))):
            raise ValueError(f"{what}[{i}]: expected finite numbers, got {[at, ml, mr]}")
        if at < prev:
            raise ValueError(f"{what}[{i}]: expected increasing positions, got {at} after {prev}")
        if not (0.0 <= ml <= 3.0 and 0.0 <= mr <= 3.0):
            raise ValueError(f"{what}[{i}]: expected 0 <= mu <= 3, got {[ml, mr]}")
        prev = at
    return v


class RoadConfig(StrictModel):
    """``[road]``: friction profile and grade (SI units; mu is a factor on the tire's friction)."""

    mu: float = Field(1.0, ge=0.0, le=3.0, description="friction factor of both sides (-)")
    mu_left: float | None = Field(None, ge=0.0, le=3.0, description="left-side base (-)")
    mu_right: float | None = Field(None, ge=0.0, le=3.0, description="right-side base (-)")
    time_steps: list[Step] = Field(
        default_factory=list, description="(t [s], mu_left, mu_right) steps, increasing t"
    )
    time_ramp: float = Field(0.0, ge=0.0, description="ramp duration of each time step (s)")
    distance_steps: list[Step] = Field(
        default_factory=list, description="(s [m], mu_left, mu_right) steps, increasing s"
    )
    distance_ramp: float = Field(0.0, ge=0.0, description="ramp length of each distance step (m)")
    grade: float = Field(
        0.0, ge=-0.5, le=0.5, description="road grade angle (rad), positive uphill"
    )

    @field_validator("time_steps")
    @classmethod
    def _time_steps(cls, v: list[Step]) -> list[Step]:
        return _check_steps(v, "time_steps")

    @field_validator("distance_steps")
    @classmethod
    def _distance_steps(cls, v: list[Step]) -> list[Step]:
        return _check_steps(v, "distance_steps")

    @classmethod
    def uniform(cls, mu: float = 1.0, grade: float = 0.0) -> RoadConfig:
        """A road with one friction level everywhere."""
        return cls(mu=mu, grade=grade)

    def packed(self) -> np.ndarray:
        """Float64 array read by :func:`road_mu` (layout in :func:`road_mu`)."""
        base_l = self.mu if self.mu_left is None else self.mu_left
        base_r = self.mu if self.mu_right is None else self.mu_right
        head = [
            float(len(self.time_steps)),
            float(len(self.distance_steps)),
            self.time_ramp,
            self.distance_ramp,
            self.grade,
            base_l,
            base_r,
        ]
        body = [x for st in self.time_steps for x in st] + [
            x for st in self.distance_steps for x in st
        ]
        return np.array(head + body, dtype=np.float64)

    def mu_at(self, t: float, s: float) -> tuple[float, float]:
        """(mu_left, mu_right) at time ``t`` (s) and wheel travelled distance ``s`` (m)."""
        r = self.packed()
        return road_mu(r, 0, t, s, 0), road_mu(r, 0, t, s, 1)


#: Road = the road configuration (the plant takes it directly).
Road = RoadConfig

#: Offsets in the packed road array.
R_NT, R_NS, R_TRAMP, R_SRAMP, R_GRADE, R_BASE = 0, 1, 2, 3, 4, 5
R_STEPS = 7


@njit(cache=True, **jit_cache.INNER)
def _ramp(z, length):
    if length > 0.0:
        z = z / length
        if z <= 0.0:
            return 0.0
        if z >= 1.0:
            return 1.0
        return z
    return 1.0 if z >= 0.0 else 0.0


@njit(cache=True, **jit_cache.NO_NRT)
def road_mu(r, off, t, s, side):
    """Friction factor of ``side`` (0 left, 1 right) at time ``t`` (s) and wheel distance ``s`` (m).

    ``r[off:]`` is :meth:`RoadConfig.packed`: ``[n_time, n_dist, time_ramp, distance_ramp, grade,
    base_left, base_right, (t, muL, muR) * n_time, (s, muL, muR) * n_dist]``.
    """
    nt = int(r[off + R_NT])
    ns = int(r[off + R_NS])
    m = r[off + R_BASE + side]
    k = off + R_STEPS
    tramp = r[off + R_TRAMP]
    for _ in range(nt):
        w = _ramp(t - r[k], tramp)
        if w > 0.0:
            m = m + (r[k + 1 + side] - m) * w
        k += 3
    sramp = r[off + R_SRAMP]
    for _ in range(ns):
        w = _ramp(s - r[k], sramp)
        if w > 0.0:
            m = m + (r[k + 1 + side] - m) * w
        k += 3
    return m
