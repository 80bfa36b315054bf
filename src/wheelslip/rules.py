"""Rules the project states once: named constants of the paper and the slip definitions, and the
validators every configuration, controller and interface shares.

>>> PAPER_PQN
(250.0, 250.0, 1450)
>>> check_lateral_order(1.0, 4.0)
>>> delay_samples(0.015, 0.005, "imu_delay")
3
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import ConfigError

#: Upper end of a driving (paper) slip ``(omega R - v)/(omega R)`` anywhere it is converted or
#: bounded (-): at 1 the wheel spins on a standing car and the ISO slip is infinite.
SLIP_CLAMP = 0.99
#: ISO slip of a driving slip at or above :data:`SLIP_CLAMP` (a spun wheel), -.
SPUN_ISO_SLIP = 99.0
#: Downforce per rear wheel, as a share of its static load, beyond which the controller's rear
#: cornering stiffness is held (-): the range its fit spans (``setup.derive.cornering_model``,
#: ``control.stability.steady_sideslip``).
DOWNFORCE_SHARE_MAX = 2.0

#: The paper's accuracy band of the extremum-seeking estimate around the true optimal slip
#: (fraction of slip: 0.25 percentage points).
ESC_BAND = 0.0025

#: The paper's MPC weights and horizon after 50 C-GLISp comparisons: P, Q (slip-velocity
#: weights, -) and N (prediction horizon, samples).
PAPER_P = 250.0
PAPER_Q = 250.0
PAPER_N = 1450
PAPER_PQN = (PAPER_P, PAPER_Q, PAPER_N)


#: Longest run one simulation takes (s): an hour of driving. Longer is a typing mistake, not a
#: session (its recording alone would pass a gigabyte at 5 ms).
MAX_DURATION = 3600.0


def check_duration(value: Any, name: str = "duration") -> float:
    """A run's duration (s), finite and in ``(0, MAX_DURATION]``; ConfigError naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not (np.isfinite(v) and 0.0 < v <= MAX_DURATION):
        raise ConfigError(
            f"{name}: expected a number of seconds in (0, {MAX_DURATION:g}], got {value!r}"
        )
    return v


def check_weight(name: str, value: Any, *, strict: bool = False, size: int = 2) -> np.ndarray:
    """A cost weight as a ``size x size`` matrix: a scalar ``w`` (finite, >= 0, > 0 if
    ``strict``) is ``w I``; a matrix must be finite, symmetric and positive semidefinite
    (definite if ``strict``). ValueError naming ``name`` otherwise."""
    if not isinstance(value, bool | str) and np.ndim(value) == 0:  # a number or a 0-d array
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: expected a number or a {size}x{size} matrix, got "
                             f"{value!r}") from None
        if not np.isfinite(v) or v < 0.0 or (strict and v == 0.0):
            need = "> 0" if strict else ">= 0"
            raise ValueError(f"{name}: expected a finite weight {need}, got {value!r}")
        return v * np.eye(size)
    try:
        m = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number or a {size}x{size} matrix, got "
                         f"{value!r}") from None
    if m.shape != (size, size):
        raise ValueError(f"{name}: expected a scalar or a {size}x{size} matrix, got shape "
                         f"{m.shape}")
    if not np.all(np.isfinite(m)) or not np.allclose(m, m.T, rtol=1e-12, atol=0.0):
        raise ValueError(f"{name}: expected a finite symmetric matrix, got {m.tolist()}")
    ev = np.linalg.eigvalsh(m)
    if ev[0] < -1e-12 * max(1.0, abs(ev[-1])) or (strict and ev[0] <= 0.0):
        kind = "definite" if strict else "semidefinite"
        raise ValueError(f"{name}: expected a positive {kind} matrix, eigenvalues {ev.tolist()}")
    return m


def check_lateral_order(a_kappa: float, a_0: float, where: str = "lateral map") -> None:
    """The lateral map's lateral accelerations (m/s^2) in order: ``0 <= a_kappa < a_0``, both
    finite; ValueError naming ``where`` otherwise."""
    if not (0.0 <= a_kappa < a_0 < float("inf")):
        raise ValueError(
            f"{where}: expected 0 <= a_kappa < a_0 (finite), got a_kappa={a_kappa}, a_0={a_0}"
        )


def delay_samples(delay: float, period: float, field: str) -> int:
    """``delay / period`` (s / s) as an integer; ConfigError naming ``field`` unless it is one
    within 1e-9 periods."""
    q = delay / period
    n = int(round(q))
    if abs(q - n) > 1e-9:
        raise ConfigError(
            f"{field}: expected a multiple of the period {period} s, got {delay} s ({q:.6g} "
            "periods)"
        )
    return n
