"""The driveline's numba building blocks: a motor's torque limits and lag target, the
limited-slip differential's locking torque (a Newton solve of the side-gear speed difference).
Each reads its motor's block of ``par`` at offset ``o`` (:data:`~.layout.OFF_MOTOR` + m
:data:`~.layout.N_MOTOR`)."""

from __future__ import annotations

import math

from .. import jit_cache
from ..jit import njit
from .layout import (
    KIND_AXLE,
    M_CSH,
    M_ETA,
    M_G,
    M_KIND,
    M_KSH,
    M_PMAX,
    M_PRE,
    M_PREG,
    M_RAMP_C,
    M_RAMP_D,
    M_TMAX,
    M_TREG,
    M_W0,
    M_WFADE,
    M_WHEEL,
    M_WMAX,
    M_XWM,
    X_OM,
)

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
def lsd_torques(par, o, wm, th_l, th_r, om_l, om_r):
    """Half-shaft torques of the compliant driveline with the massless-side-gear LSD.

    Returns ``(T_shaft_L, T_shaft_R, T_in, dT, z)``: shaft torques (N m, positive driving the
    wheel), their sum ``T_in``, the clutch's difference torque ``dT = T_L - T_R`` and the
    side-gear speed difference ``z = w_sL - w_sR`` (rad/s).
    """
    k = par[o + M_KSH]
    c = par[o + M_CSH]
    wc = wm / par[o + M_G]
    t_in = k * (th_l + th_r) + c * (2.0 * wc - om_l - om_r)
    ramp = par[o + M_RAMP_D] if t_in >= 0.0 else par[o + M_RAMP_C]
    t_lock = par[o + M_PRE] + ramp * abs(t_in)
    b = c * (om_l - om_r) - k * (th_l - th_r)
    z = lsd_speed_difference(b, c, t_lock, par[o + M_W0])
    d_t = -t_lock * math.tanh(z / par[o + M_W0])
    t_l = 0.5 * (t_in + d_t)
    t_r = 0.5 * (t_in - d_t)
    return t_l, t_r, t_in, d_t, z


@njit(cache=True, **jit_cache.NO_NRT)
def motor_torques(par, o, wm, tm_state, cmd):
    """Motor: ``(target, actual, at_driveline)`` torques (N m).

    ``target`` = command clipped to the torque limits (regen limit faded out below
    ``regen_fade_speed``, drive limit faded out over the last ``REV_LIMIT_BAND`` below
    ``speed_max``, the inverter's rev limiter), the lag state follows it; ``actual`` = lag state
    clipped to the power limits; ``at_driveline`` = actual x efficiency when driving,
    / efficiency when regenerating.
    """
    wf = par[o + M_WFADE]
    if wf > 0.0:
        fade = min(max(wm / wf, 0.0), 1.0)
    else:
        fade = 1.0
    wmax = par[o + M_WMAX]
    rev = min(max((wmax - wm) / (REV_LIMIT_BAND * wmax), 0.0), 1.0)
    tgt = min(max(cmd, -par[o + M_TREG] * fade), par[o + M_TMAX] * rev)
    aw = max(abs(wm), 1.0)
    act = min(tm_state, par[o + M_PMAX] / aw)
    act = max(act, -par[o + M_PREG] / aw)
    eff = act * par[o + M_ETA] if act >= 0.0 else act / par[o + M_ETA]
    return tgt, act, eff


@njit(cache=True, **jit_cache.NO_NRT)
def motor_speed(par, o, x):
    """The speed of motor block ``o`` (rad/s): its state for an axle motor, its wheel's speed
    times its reduction for a wheel motor."""
    if par[o + M_KIND] == KIND_AXLE:
        return x[int(par[o + M_XWM])]
    return par[o + M_G] * x[X_OM + int(par[o + M_WHEEL])]


