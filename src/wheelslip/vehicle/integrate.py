"""The plant's fixed-step RK4 over the right-hand side of :mod:`.dynamics`, with each motor
command's transport delay as a ring buffer; one call per controller period.

The tire's Magic Formula version is a compile-time constant of the right-hand side (only the
version in use compiles): the entry points :data:`INTEGRATE_MF52` and :data:`INTEGRATE_MF6`
(closures over the constant around :func:`integrate_v`), for compiled callers that know the
version (the closed loop of :mod:`wheelslip.sim.compiled`), and :func:`integrator`, which gives
Python callers the one of a parameter vector's version.
"""

from __future__ import annotations

import math

import numpy as np

from .. import jit_cache
from ..aot import ahead_versions
from ..jit import njit
from ..tire.coefficients import FITTYP
from ..tire.kernel import MF6_FITTYP_MIN
from .dynamics import input_rates, rhs_v, tire_rows_entry
from .layout import (
    M_ND,
    M_U,
    N_MOTOR,
    NU,
    NX_MAX,
    OFF_BOUNDS,
    OFF_MOTOR,
    OFF_ROAD,
    OFF_TIRE,
    P_NMOT,
    P_NX,
)
from .road import R_NT

#: Rows of the integrator's scratch (:func:`new_work`): k1..k4, the stage state, the state of
#: the last output evaluation, and its time, steering and a valid flag.
WORK_ROWS = 7


def new_work() -> np.ndarray:
    """The scratch of :func:`integrate_with` (zeros: no output evaluation to reuse yet)."""
    return np.zeros((WORK_ROWS, NX_MAX))


def tire_version(par: np.ndarray) -> bool:
    """True if the plant parameter vector ``par`` carries an MF 6.1/6.2 tire, False for MF 5.2."""
    return bool(par[OFF_TIRE + FITTYP] > MF6_FITTYP_MIN)


@njit(cache=True, inline="always")
def integrate_v(x, t0, u, par, dbuf, dpos, n, dt, out, p4, work, uu, v6):
    """:func:`integrate_with` of tire version ``v6`` (a compile-time constant, see
    :func:`tire_version`), inlined by numba into its callers (the entry points below), so that
    it is not compiled (and optimised once more) as a function of its own.

    The first stage of a call reuses the derivative of the previous call's output evaluation
    when that was at the same state and steering and at the same time, or on a road without
    friction steps in time (the time enters only there): the next period of a loop. The
    right-hand side depends on the other inputs only through :func:`.dynamics.input_rates`,
    which is recomputed. Bit for bit the same as evaluating it; one right-hand side of nine
    saved."""
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xs = work[4]
    xl = work[5]  # the state of the last output evaluation, its derivative in k1
    last = work[6]  # its time, steering, valid flag
    nx = int(par[P_NX])
    nmot = int(par[P_NMOT])
    for m in range(nmot):  # n = 0: the outputs with the commands now acting
        o = OFF_MOTOR + m * N_MOTOR
        ui = int(par[o + M_U])
        uu[ui] = dbuf[m, dpos[m]] if par[o + M_ND] > 0 else u[ui]
    uu[1] = u[1]
    uu[2] = u[2]
    cd = math.cos(u[2])
    sd = math.sin(u[2])
    h2 = 0.5 * dt
    same_t = last[0] == t0 or par[OFF_ROAD + R_NT] == 0.0
    reuse = n > 0 and last[2] == 1.0 and same_t and last[1] == u[2]
    if reuse:
        for q in range(nx):
            if not x[q] == xl[q]:
                reuse = False
                break
    # want_out flags as run-time booleans: literal True/False would compile the rhs twice
    final = np.bool_(True)
    stage = np.bool_(False)
    for j in range(n):
        for m in range(nmot):
            o = OFF_MOTOR + m * N_MOTOR
            ui = int(par[o + M_U])
            nd = int(par[o + M_ND])
            if nd > 0:
                pos = dpos[m]
                uu[ui] = dbuf[m, pos]
                dbuf[m, pos] = u[ui]
                dpos[m] = (pos + 1) % nd
            else:
                uu[ui] = u[ui]
        t = t0 + j * dt
        if j == 0 and reuse:
            input_rates(x, uu, par, k1)
        else:
            rhs_v(t, x, uu, par, p4, k1, out, v6, stage, cd, sd)
        for q in range(nx):
            xs[q] = x[q] + h2 * k1[q]
        rhs_v(t + h2, xs, uu, par, p4, k2, out, v6, stage, cd, sd)
        for q in range(nx):
            xs[q] = x[q] + h2 * k2[q]
        rhs_v(t + h2, xs, uu, par, p4, k3, out, v6, stage, cd, sd)
        for q in range(nx):
            xs[q] = x[q] + dt * k3[q]
        rhs_v(t + dt, xs, uu, par, p4, k4, out, v6, stage, cd, sd)
        for q in range(nx):
            x[q] += dt / 6.0 * (k1[q] + 2.0 * (k2[q] + k3[q]) + k4[q])
    tf = t0 + n * dt
    rhs_v(tf, x, uu, par, p4, k1, out, v6, final, cd, sd)
    for q in range(nx):
        xl[q] = x[q]
    last[0] = tf
    last[1] = u[2]
    last[2] = 1.0
    for q in range(nx):
        v = x[q]
        if not (abs(v) <= par[OFF_BOUNDS + q]):
            return q
    return -1


def _integrator_of(v6: bool):
    """The compiled :func:`integrate_with` of tire version ``v6`` (a closure over the constant:
    numba keys its disk cache on the closure's value, so both versions are cached apart)."""

    @njit(cache=True, **jit_cache.NO_NRT)
    def integrate_with_version(x, t0, u, par, dbuf, dpos, n, dt, out, p4, work, uu):
        return integrate_v(x, t0, u, par, dbuf, dpos, n, dt, out, p4, work, uu, v6)

    return integrate_with_version


#: The compiled entry points of MF 5.2 and MF 6.x (each compiles on first use); compiled code
#: picks one with a constant (e.g. a closure's ``v6``: numba prunes the other branch).
INTEGRATE_MF52 = _integrator_of(False)
INTEGRATE_MF6 = _integrator_of(True)
#: ... indexed by :func:`tire_version`
_INTEGRATORS = (INTEGRATE_MF52, INTEGRATE_MF6)
#: ... as called from Python (built ahead of time, :mod:`wheelslip.aot`)
_ENTRIES = ahead_versions(
    "integrate", _INTEGRATORS, "i8(f8[::1], f8, f8[::1], f8[::1], f8[:, ::1], i8[::1], i8, f8, "
    "f8[::1], f8[:, ::1], f8[:, ::1], f8[::1])")


def integrator(par: np.ndarray):
    """The compiled :func:`integrate_with` for the tire version of ``par`` (look it up once and
    call it every period)."""
    return _ENTRIES[tire_version(par)]


def integrate_with(x, t0, u, par, dbuf, dpos, n, dt, out, p4, work, uu):
    """:func:`integrate` with its scratch given (for a loop that calls it every period):
    ``p4`` = :func:`tire_rows` of ``par``, ``work`` from :func:`new_work` (kept between the
    calls of one run) and ``uu`` (NU,) of any content.
    ``n = 0`` only computes the outputs at ``x`` (the plant's reset does)."""
    return integrator(par)(x, t0, u, par, dbuf, dpos, n, dt, out, p4, work, uu)


def integrate(x, t0, u, par, dbuf, dpos, n, dt, out):
    """Advance ``x`` in place by ``n`` RK4 steps of ``dt`` from time ``t0``.

    ``u`` (:data:`~.layout.NU`: motor 0's torque command, brake pedal, steering, the other
    motors' commands) is held for the ``n`` steps. Motor ``m``'s command passes its transport
    delay of ``par[M_ND]`` steps (ring buffer ``dbuf[m]``, position ``dpos[m]``). ``out``
    receives the outputs at the final state. Returns the index of the first state that is
    non-finite or outside its bound, or -1.
    """
    return integrate_with(x, t0, u, par, dbuf, dpos, n, dt, out, tire_rows_entry(par), new_work(),
                          np.empty(NU))
