"""The plant's fixed-step RK4 over the right-hand side of :mod:`.dynamics`, with the motor
command's transport delay as a ring buffer; one call per controller period."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import jit_cache
from .dynamics import _rhs, tire_rows
from .layout import (
    NU,
    NX,
    OFF_BOUNDS,
)

jit_cache.install()  # numba's cache follows this module's imports (before anything compiles)


@njit(cache=True)
def integrate(x, t0, u, par, dbuf, dpos, n, dt, out):
    """Advance ``x`` in place by ``n`` RK4 steps of ``dt`` from time ``t0``.

    ``u`` = (motor torque command, brake pedal, steering), held for the ``n`` steps. The motor
    command passes a transport delay of ``len(dbuf)`` steps (ring buffer ``dbuf``, position
    ``dpos[0]``). ``out`` receives the outputs at the final state. Returns the index of the first
    state that is non-finite or outside its bound, or -1.
    """
    return integrate_with(x, t0, u, par, dbuf, dpos, n, dt, out, tire_rows(par),
                          np.empty((5, NX)), np.empty(NU))


@njit(cache=True)
def integrate_with(x, t0, u, par, dbuf, dpos, n, dt, out, p4, work, uu):
    """:func:`integrate` with its scratch given (for a loop that calls it every period):
    ``p4`` = :func:`tire_rows` of ``par``, ``work`` (5, NX) and ``uu`` (NU,) of any content.
    ``n = 0`` only computes the outputs at ``x`` (the plant's reset does)."""
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xs = work[4]
    nd = dbuf.shape[0]
    uu[0] = dbuf[dpos[0]] if nd > 0 else u[0]  # n = 0: the outputs with the command now acting
    uu[1] = u[1]
    uu[2] = u[2]
    cd = math.cos(u[2])
    sd = math.sin(u[2])
    h2 = 0.5 * dt
    # want_out flags as run-time booleans: literal True/False would compile the rhs twice
    final = np.bool_(True)
    stage = np.bool_(False)
    for j in range(n):
        if nd > 0:
            pos = dpos[0]
            uu[0] = dbuf[pos]
            dbuf[pos] = u[0]
            dpos[0] = (pos + 1) % nd
        else:
            uu[0] = u[0]
        t = t0 + j * dt
        _rhs(t, x, uu, par, p4, k1, out, stage, cd, sd)
        for q in range(NX):
            xs[q] = x[q] + h2 * k1[q]
        _rhs(t + h2, xs, uu, par, p4, k2, out, stage, cd, sd)
        for q in range(NX):
            xs[q] = x[q] + h2 * k2[q]
        _rhs(t + h2, xs, uu, par, p4, k3, out, stage, cd, sd)
        for q in range(NX):
            xs[q] = x[q] + dt * k3[q]
        _rhs(t + dt, xs, uu, par, p4, k4, out, stage, cd, sd)
        for q in range(NX):
            x[q] += dt / 6.0 * (k1[q] + 2.0 * (k2[q] + k3[q]) + k4[q])
    _rhs(t0 + n * dt, x, uu, par, p4, k1, out, final, cd, sd)
    for q in range(NX):
        v = x[q]
        if not (abs(v) <= par[OFF_BOUNDS + q]):
            return q
    return -1

