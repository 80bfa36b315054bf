"""The driveline's numba building blocks: the motor's torque limits and lag target, the
limited-slip differential's locking torque (a Newton solve of the side-gear speed difference)."""

from __future__ import annotations

import math

from numba import njit

from .. import jit_cache
from .layout import (
    P_CSH,
    P_ETA,
    P_G,
    P_KSH,
    P_PMAX,
    P_PRE,
    P_PREG,
    P_RAMP_C,
    P_RAMP_D,
    P_TMAX,
    P_TREG,
    P_W0,
    P_WFADE,
    P_WMAX,
)

jit_cache.install()  # numba's cache follows this module's imports (before anything compiles)

#: Fraction of ``speed_max`` over which the drive torque limit fades to zero (rev limiter).
REV_LIMIT_BAND = 0.03

@njit(cache=True)
def lsd_speed_difference(b, c, t_lock, w0):
    """Side-gear speed difference ``z`` (rad/s) solving ``c z + T_lock tanh(z/w0) = b``.

    The left side is strictly increasing in z (c > 0), so the root is unique. For ``b >= 0`` the
    function is concave on z >= 0 and both starting points below are lower bounds of the root, so
    Newton's iterates rise monotonically to it (no overshoot); ``b < 0`` by symmetry.
    """
    ab = abs(b)
    if ab == 0.0:
        return 0.0
    z = max(ab / (c + t_lock / w0), (ab - t_lock) / c)
    for _ in range(60):
        th = math.tanh(z / w0)
        g = c * z + t_lock * th - ab
        dg = c + t_lock / w0 * (1.0 - th * th)
        dz = -g / dg
        z += dz
        if abs(dz) <= 1e-14 * (1.0 + abs(z)):
            break
    return z if b > 0.0 else -z


@njit(cache=True, **jit_cache.NO_NRT)
def lsd_torques(par, wm, th_l, th_r, om_l, om_r):
    """Half-shaft torques of the compliant driveline with the massless-side-gear LSD.

    Returns ``(T_shaft_L, T_shaft_R, T_in, dT, z)``: shaft torques (N m, positive driving the
    wheel), their sum ``T_in``, the clutch's difference torque ``dT = T_L - T_R`` and the
    side-gear speed difference ``z = w_sL - w_sR`` (rad/s).
    """
    k = par[P_KSH]
    c = par[P_CSH]
    wc = wm / par[P_G]
    t_in = k * (th_l + th_r) + c * (2.0 * wc - om_l - om_r)
    ramp = par[P_RAMP_D] if t_in >= 0.0 else par[P_RAMP_C]
    t_lock = par[P_PRE] + ramp * abs(t_in)
    b = c * (om_l - om_r) - k * (th_l - th_r)
    z = lsd_speed_difference(b, c, t_lock, par[P_W0])
    d_t = -t_lock * math.tanh(z / par[P_W0])
    t_l = 0.5 * (t_in + d_t)
    t_r = 0.5 * (t_in - d_t)
    return t_l, t_r, t_in, d_t, z


@njit(cache=True, **jit_cache.NO_NRT)
def motor_torques(par, wm, tm_state, cmd):
    """Motor: ``(target, actual, at_driveline)`` torques (N m).

    ``target`` = command clipped to the torque limits (regen limit faded out below
    ``regen_fade_speed``, drive limit faded out over the last ``REV_LIMIT_BAND`` below
    ``speed_max``, the inverter's rev limiter), the lag state follows it; ``actual`` = lag state
    clipped to the power limits; ``at_driveline`` = actual x efficiency when driving,
    / efficiency when regenerating.
    """
    wf = par[P_WFADE]
    if wf > 0.0:
        fade = min(max(wm / wf, 0.0), 1.0)
    else:
        fade = 1.0
    wmax = par[P_WMAX]
    rev = min(max((wmax - wm) / (REV_LIMIT_BAND * wmax), 0.0), 1.0)
    tgt = min(max(cmd, -par[P_TREG] * fade), par[P_TMAX] * rev)
    aw = max(abs(wm), 1.0)
    act = min(tm_state, par[P_PMAX] / aw)
    act = max(act, -par[P_PREG] / aw)
    eff = act * par[P_ETA] if act >= 0.0 else act / par[P_ETA]
    return tgt, act, eff


