"""Slip definitions and the one place where they are converted.

Two definitions are in use:

* ISO-W longitudinal slip (the tire model's), ``kappa = (omega r - vx) / |vx|``.
* The paper's definitions: braking ``(omega r - vx) / vx`` (same as ISO for vx > 0) and driving
  ``(omega r - vx) / (omega r)``.

Never convert inline; call these functions. All slips are fractions (not percent).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .rules import SLIP_CLAMP, SPUN_ISO_SLIP

#: Speeds below this (m/s) are treated as this value in denominators to keep slip finite.
V_EPS = 0.1


def slip_velocity(omega: ArrayLike, vx: ArrayLike, radius: float) -> np.ndarray:
    """Slip velocity ``omega r - vx`` (m/s); positive when the wheel spins faster than the road."""
    return np.asarray(omega) * radius - np.asarray(vx)


def iso_slip(omega: ArrayLike, vx: ArrayLike, radius: float) -> np.ndarray:
    """ISO-W longitudinal slip ``(omega r - vx) / |vx|`` (-), denominator floored at V_EPS."""
    vx = np.asarray(vx, dtype=float)
    return slip_velocity(omega, vx, radius) / np.maximum(np.abs(vx), V_EPS)


def paper_slip(omega: ArrayLike, vx: ArrayLike, radius: float) -> np.ndarray:
    """The paper's slip (-): driving definition where the wheel is faster than the road
    (``vslip / (omega r)``), braking definition otherwise (``vslip / vx``)."""
    vw = np.asarray(omega, dtype=float) * radius
    vx = np.asarray(vx, dtype=float)
    vs = vw - vx
    den = np.where(vs > 0, np.abs(vw), np.abs(vx))
    return vs / np.maximum(den, V_EPS)


def driving_to_iso(kappa_driving: ArrayLike) -> np.ndarray:
    """Paper driving slip ``s = vs/(omega r)`` to ISO slip ``k = vs/vx``: ``k = s / (1 - s)``."""
    s = np.asarray(kappa_driving, dtype=float)
    return s / (1.0 - s)


def iso_to_driving(kappa_iso: ArrayLike) -> np.ndarray:
    """ISO slip ``k = vs/vx`` (k > -1) to the paper's driving slip ``s = vs/(omega r)``."""
    k = np.asarray(kappa_iso, dtype=float)
    return k / (1.0 + k)


def slip_velocity_reference(kappa_ref: ArrayLike, vx: ArrayLike) -> np.ndarray:
    """Slip-velocity reference (m/s) for the MPC from a signed slip reference (paper definitions).

    Positive ``kappa_ref`` is a driving slip: ``vs = omega r - vx`` with ``s = vs/(omega r)`` gives
    ``vs = s vx / (1 - s)``. Negative ``kappa_ref`` is a braking slip: ``vs = kappa vx``.
    """
    k = np.asarray(kappa_ref, dtype=float)
    vx = np.asarray(vx, dtype=float)
    return np.where(k > 0, k * vx / (1.0 - np.clip(k, None, SLIP_CLAMP)), k * vx)


# --- Scalar versions for controller hot paths (plain floats, no numpy allocation; the exported C
# controller implements exactly these). They equal the array functions above for scalar input.


def slip_velocity_scalar(omega: float, vx: float, radius: float) -> float:
    """Scalar :func:`slip_velocity`: ``omega r - vx`` (m/s)."""
    return omega * radius - vx


def paper_slip_scalar(omega: float, vx: float, radius: float) -> float:
    """Scalar :func:`paper_slip` (-): driving definition if ``omega r > vx``, braking otherwise."""
    vw = omega * radius
    vs = vw - vx
    den = abs(vw) if vs > 0.0 else abs(vx)
    return vs / (den if den > V_EPS else V_EPS)


def iso_to_driving_scalar(kappa_iso: float) -> float:
    """Scalar :func:`iso_to_driving` (-)."""
    return kappa_iso / (1.0 + kappa_iso)


def driving_to_iso_scalar(kappa_driving: float) -> float:
    """Scalar :func:`driving_to_iso` (-), for a driving slip below
    :data:`~wheelslip.rules.SLIP_CLAMP` (:data:`~wheelslip.rules.SPUN_ISO_SLIP` above: a spun
    wheel)."""
    return kappa_driving / (1.0 - kappa_driving) if kappa_driving < SLIP_CLAMP else SPUN_ISO_SLIP


def slip_velocity_reference_scalar(kappa_ref: float, vx: float) -> float:
    """Scalar :func:`slip_velocity_reference` (m/s) from a signed slip reference (paper defs)."""
    if kappa_ref > 0.0:
        return kappa_ref * vx / (1.0 - (kappa_ref if kappa_ref < SLIP_CLAMP else SLIP_CLAMP))
    return kappa_ref * vx
