"""Equations of motion of the car: the numba right-hand side ``rhs(t, x, u, par)`` (and the
recorder outputs it computes on the way) and the tire-road blocks it is made of. The equations
are written out in ``docs/vehicle.md``; :mod:`.reference` is an independent plain-numpy
formulation of the same right-hand side that the tests compare against; :mod:`.integrate` steps
it (RK4) once per controller period.

Conventions: ISO-W axes (x forward, y left, z up), wheels ordered FL, FR, RL, RR, SI units.

``x``, ``u`` and ``par`` follow :mod:`.layout`: ``par`` is one float64 vector, the vehicle block
(indices ``P_*``), the tire block (the tire's packed Magic Formula coefficients, MF 5.2 or 6.x,
at ``OFF_TIRE``), the divergence bounds of the state (at ``OFF_BOUNDS``) and the packed road (at
``OFF_ROAD``, variable length), built by :func:`.packing.pack_parameters`.
"""

from __future__ import annotations

import math

import numpy as np

from .. import jit_cache
from ..aot import ahead
from ..jit import njit
from ..slip import V_EPS
from ..tire import fastmath as fm
from ..tire.coefficients import FNOMIN, LFZO, LMUX, LMUY, N_COEF, PDX1, PDX2, PDY1, PDY2
from ..tire.kernel import (
    apply_road_friction,
    effective_rolling_radius_v,
    is_mf6,
    low_speed_forces_v,
    rolling_resistance_moment_v,
    slip_stiffnesses_v,
    transient_slip_rates_v,
)
from .driveline import (
    lsd_torques,
    motor_speed,
    motor_torques,
)
from .layout import (
    KIND_AXLE,
    M_BV,
    M_CSH,
    M_G,
    M_JEQ,
    M_KIND,
    M_OLSD,
    M_OUT,
    M_TAU,
    M_U,
    M_WHEEL,
    M_XTH,
    M_XTM,
    M_XWM,
    N_MOTOR,
    NOUT_MAX,
    O_ALP,
    O_AX,
    O_AY,
    O_DOWN,
    O_DRAG,
    O_DW,
    O_FX,
    O_FY,
    O_FZ,
    O_KAP,
    O_KE,
    O_KT,
    O_MU,
    O_OM,
    O_PAERO,
    O_PBR,
    O_PDL,
    O_PLSD,
    O_PM,
    O_PROLL,
    O_PSL,
    O_RE,
    O_TB,
    O_TC,
    O_TM,
    O_TMT,
    O_TSHL,
    O_TSHR,
    O_VX,
    O_VXW,
    O_WM,
    O_X,
    OFF_MOTOR,
    OFF_ROAD,
    OFF_TIRE,
    P_A,
    P_ABAL,
    P_B,
    P_CHI,
    P_GAMF,
    P_GAMR,
    P_GRAV,
    P_H,
    P_IWF,
    P_IWR,
    P_IZ,
    P_KDOWN,
    P_KDRAG,
    P_M,
    P_NMOT,
    P_NX,
    P_ODRV,
    P_TAU_B,
    P_TAU_H,
    P_TAU_LT,
    P_TBBAL,
    P_TBMAX,
    P_TF,
    P_TR,
    X_AT,
    X_AXF,
    X_AYF,
    X_BR,
    X_KT,
    X_OM,
    X_PSI,
    X_R,
    X_S,
    X_VX,
    X_VY,
    X_X,
    X_Y,
)
from .road import R_GRADE, road_mu

#: Below this wheel speed (m/s) the relaxation lengths shrink with the secant slip stiffness.
V_NL = 5.0
#: Floor of the secant/initial slip-stiffness ratio (-).
R_MIN = 1e-3


# ---------------------------------------------------------------- building blocks
@njit(cache=True, **jit_cache.NO_NRT)
def deflection_ratios(p, fz, gamma_s, kappa_t, alpha_t, v6):
    """Relaxation-length factors ``clip((s_lim / |s|)^2, R_MIN, 1)`` per direction, with
    ``s_lim = D / |K|`` the slip at which the linear force ``K s`` reaches the peak ``D = mu Fz``
    (MF peak factor at this load, road-scaled). Squared so that releasing a saturated transient
    slip at standstill moves the contact by about the carcass deflection at the friction limit,
    ``sigma s_lim``, and not more (see docs/vehicle.md). ``gamma_s``: sin of the camber,
    ``v6``: the tire version (constant)."""
    if fz <= 0.0:
        return 1.0, 1.0
    kx0, ky0 = slip_stiffnesses_v(p, fz, gamma_s, v6)
    fz0 = p[FNOMIN] * p[LFZO]
    dfz = (fz - fz0) / fz0
    dxp = abs((p[PDX1] + p[PDX2] * dfz) * p[LMUX]) * fz
    dyp = abs((p[PDY1] + p[PDY2] * dfz) * p[LMUY]) * fz
    rx = 1.0
    ak = abs(kappa_t) * abs(kx0)
    if ak > dxp:
        rx = max((dxp / ak) ** 2, R_MIN)
    ry = 1.0
    aa = abs(alpha_t) * abs(ky0)
    if aa > dyp:
        ry = max((dyp / aa) ** 2, R_MIN)
    return rx, ry


@njit(cache=True, **jit_cache.NO_NRT)
def iso_slip_scalar(omega, vx, radius):
    """ISO-W slip ``(omega r - vx)/max(|vx|, V_EPS)``: the scalar twin of
    :func:`wheelslip.slip.iso_slip` (a test checks they agree)."""
    return (omega * radius - vx) / max(abs(vx), V_EPS)


@njit(cache=True, **jit_cache.NO_NRT)
def input_rates(x, u, par, dx):
    """The rates of the right-hand side that the inputs ``u`` drive directly, written into
    ``dx``: each motor's torque lag toward its limited command (``u[M_U]``) and the brake
    pressure lag toward the pedal ``u[1]`` (the rest of ``dx`` depends on ``u`` only through
    the steering)."""
    for m in range(int(par[P_NMOT])):
        o = OFF_MOTOR + m * N_MOTOR
        xt = int(par[o + M_XTM])
        tgt, _, _ = motor_torques(par, o, motor_speed(par, o, x), x[xt], u[int(par[o + M_U])])
        dx[xt] = (tgt - x[xt]) / par[o + M_TAU]
    pedal = min(max(u[1], 0.0), 1.0)
    dx[X_BR] = (pedal - x[X_BR]) / par[P_TAU_B]


@njit(cache=True, **jit_cache.NO_NRT)
def drive_unit(par, o, x, u, dx):
    """Motor block ``o``'s drive: writes its speed and twist rates into ``dx`` (an axle motor)
    and returns ``(target, actual, wm, torque into the left/only wheel, into the right wheel,
    inertia it adds to its wheel, driveline loss power, LSD loss power, LSD torque, LSD speed
    difference, kinetic energy of its rotor)``; torques N m, speeds rad/s, powers W, J."""
    wm = motor_speed(par, o, x)
    tgt, t_act, t_eff = motor_torques(par, o, wm, x[int(par[o + M_XTM])], u[int(par[o + M_U])])
    g = par[o + M_G]
    if par[o + M_KIND] == KIND_AXLE:
        xth = int(par[o + M_XTH])
        il = X_OM + int(par[o + M_WHEEL])
        t_l, t_r, t_in, d_t, z = lsd_torques(par, o, wm, x[xth], x[xth + 1], x[il], x[il + 1])
        wc = wm / g
        w_sl = wc + 0.5 * z
        w_sr = wc - 0.5 * z
        dx[int(par[o + M_XWM])] = (t_eff - t_in / g - par[o + M_BV] * wm) / par[o + M_JEQ]
        dx[xth] = w_sl - x[il]
        dx[xth + 1] = w_sr - x[il + 1]
        csh = par[o + M_CSH]
        p_dl = (
            (t_act - t_eff) * wm
            + par[o + M_BV] * wm * wm
            + csh * (w_sl - x[il]) ** 2
            + csh * (w_sr - x[il + 1]) ** 2
        )
        ke = 0.5 * par[o + M_JEQ] * wm * wm
        return tgt, t_act, wm, t_l, t_r, 0.0, p_dl, -0.5 * d_t * z, 0.5 * d_t, z, ke
    # a wheel motor, rigid through its reduction: its rotor's inertia and drag seen at the wheel
    bv = par[o + M_BV]
    t_w = g * t_eff - g * bv * wm
    p_dl = (t_act - t_eff) * wm + bv * wm * wm
    return tgt, t_act, wm, t_w, 0.0, g * g * par[o + M_JEQ], p_dl, 0.0, 0.0, 0.0, 0.0


# ---------------------------------------------------------------- right-hand side
@njit(cache=True, **jit_cache.NO_NRT)
def rhs_into(t, x, u, par, p4, dx, out, want_out=True):
    """Right-hand side ``dx = f(t, x, u)`` written into ``dx``; with ``want_out`` ``out`` gets
    the outputs (:data:`CHANNELS`) at this state (the RK4 stages skip them; ``dx`` is the same
    either way). ``p4`` is a (4, N_COEF) scratch holding one tire coefficient row per wheel
    (LMUX, LMUY set here to tire value x road mu). The tire version is read at run time here
    (both versions compile, for tests and analysis); the integrator calls :func:`rhs_v`."""
    cd = math.cos(u[2])
    sd = math.sin(u[2])
    if is_mf6(p4[0]):
        rhs_v(t, x, u, par, p4, dx, out, True, want_out, cd, sd)
    else:
        rhs_v(t, x, u, par, p4, dx, out, False, want_out, cd, sd)


@njit(cache=True, **jit_cache.NO_NRT)
def rhs_v(t, x, u, par, p4, dx, out, v6, want_out, cd, sd):
    """:func:`rhs_into` of tire version ``v6``, a compile-time constant: the wheel loop runs the
    tire kernel's straight-line code of that version (its ``*_v`` functions) and only that
    version compiles. ``cd``, ``sd``: cosine and sine of the steering angle ``u[2]`` (constant
    over a period); ``want_out`` (run time): write ``out``."""
    m = par[P_M]
    a = par[P_A]
    bb = par[P_B]
    h = par[P_H]
    ell = a + bb
    g = par[P_GRAV]
    grade = par[OFF_ROAD + R_GRADE]
    vx = x[X_VX]
    vy = x[X_VY]
    r = x[X_R]

    # aero
    drag = par[P_KDRAG] * vx * abs(vx)
    down = par[P_KDOWN] * vx * vx

    # vertical loads: static + aero + quasi-static transfer from the filtered accelerations
    wgt = m * g * math.cos(grade)
    dlong = m * h * x[X_AXF] / ell
    fz_f = 0.5 * (wgt * bb / ell + par[P_ABAL] * down - dlong)
    fz_r = 0.5 * (wgt * a / ell + (1.0 - par[P_ABAL]) * down + dlong)
    dlat_f = par[P_CHI] * m * h * x[X_AYF] / par[P_TF]
    dlat_r = (1.0 - par[P_CHI]) * m * h * x[X_AYF] / par[P_TR]

    # drivetrain: motor 0 (the rear), then the others of a multi-motor layout; the wheels'
    # drive torques td* and the inertias ji* that wheel motors add (an axle motor: 0)
    nmot = int(par[P_NMOT])
    td0 = 0.0
    td1 = 0.0
    td2 = 0.0
    td3 = 0.0
    ji0 = 0.0
    ji1 = 0.0
    ji2 = 0.0
    ji3 = 0.0
    tgt0 = t_act0 = wm0 = tc0 = z0 = 0.0
    p_motor = p_dl = p_lsd = ke_rot = 0.0
    for mi in range(nmot):
        o = OFF_MOTOR + mi * N_MOTOR
        tgt, t_act, wm, t_l, t_r, j_add, pdl, plsd, tc, z, ke_m = drive_unit(par, o, x, u, dx)
        wheel = int(par[o + M_WHEEL])  # each wheel is driven by one motor at most
        axle = par[o + M_KIND] == KIND_AXLE
        if wheel == 0:
            td0 = t_l
            ji0 = j_add
            if axle:
                td1 = t_r
        elif wheel == 1:
            td1 = t_l
            ji1 = j_add
        elif wheel == 2:
            td2 = t_l
            ji2 = j_add
            if axle:
                td3 = t_r
        else:
            td3 = t_l
            ji3 = j_add
        if mi == 0:  # the sums start at motor 0's values (bit for bit a one-motor car's)
            tgt0, t_act0, wm0, tc0, z0 = tgt, t_act, wm, tc, z
            p_motor, p_dl, p_lsd, ke_rot = t_act * wm, pdl, plsd, ke_m
        else:
            p_motor += t_act * wm
            p_dl += pdl
            p_lsd += plsd
            ke_rot += ke_m
            if want_out:
                oo = int(par[o + M_OUT])
                out[oo] = t_act
                out[oo + 1] = tgt
                out[oo + 2] = wm
                ol = int(par[o + M_OLSD])
                if ol >= 0:
                    out[ol] = tc
                    out[ol + 1] = z
    if want_out and nmot > 1:
        oo = int(par[OFF_MOTOR + M_OUT])
        out[oo] = t_act0
        out[oo + 1] = tgt0
        out[oo + 2] = wm0
        od = int(par[P_ODRV])
        out[od] = td0
        out[od + 1] = td1

    brk = max(x[X_BR], 0.0)
    sfx = 0.0
    sfy = 0.0
    mz = 0.0
    p_slip = 0.0
    p_roll = 0.0
    p_brake = 0.0
    ke = 0.0
    if want_out:
        ke = 0.5 * m * (vx * vx + vy * vy) + 0.5 * par[P_IZ] * r * r + ke_rot
    s_cg = x[X_S]
    gs_f = fm.sin(par[P_GAMF])  # sin of the cambers, as the tire kernel takes them
    gs_r = fm.sin(par[P_GAMR])
    for i in range(4):
        front = i < 2
        left = i % 2 == 0
        xi = a if front else -bb
        yi = (0.5 * par[P_TF] if front else 0.5 * par[P_TR]) * (1.0 if left else -1.0)
        if front:
            fz = fz_f + (-dlat_f if left else dlat_f)
            ci, si = cd, sd
            gam = par[P_GAMF]
            gs = gs_f
            iw = par[P_IWF] + (ji0 if left else ji1)
            t_drive = td0 if left else td1
            tb_cap = brk * par[P_TBMAX] * par[P_TBBAL] * 0.5
        else:
            fz = fz_r + (-dlat_r if left else dlat_r)
            ci, si = 1.0, 0.0
            gam = par[P_GAMR]
            gs = gs_r
            iw = par[P_IWR] + (ji2 if left else ji3)
            t_drive = td2 if left else td3
            tb_cap = brk * par[P_TBMAX] * (1.0 - par[P_TBBAL]) * 0.5
        if fz < 0.0:
            fz = 0.0
        mu = road_mu(par, OFF_ROAD, t, s_cg + xi, 0 if left else 1)
        pw = p4[i]
        apply_road_friction(pw, par[OFF_TIRE : OFF_TIRE + N_COEF], mu)

        # contact-centre velocity in the wheel frame
        vcx = vx - r * yi
        vcy = vy + r * xi
        vxw = ci * vcx + si * vcy
        vyw = -si * vcx + ci * vcy
        om = x[X_OM + i]
        re = effective_rolling_radius_v(pw, fz, om, v6)
        vsx = vxw - om * re
        kt = x[X_KT + i]
        at = x[X_AT + i]
        # |vx| keeps the lateral force opposing the lateral slip when vx jitters around 0 at
        # standstill (the MF's sgn(vx) on alpha* is meant for steady reverse driving)
        avx = abs(vxw)
        # right wheels carry the mirror image of the (left-side) tire: the lateral inputs and
        # Fy times -1 (exact), so that the tire code has one call site and compiles once
        mirror = 1.0 if left else -1.0
        fx, fy = low_speed_forces_v(pw, fz, kt, mirror * at, gam, gs, avx, vsx, mirror * vyw,
                                    v6)
        fy = mirror * fy
        dk, da = transient_slip_rates_v(pw, fz, gs, kt, at, vsx, vyw, vxw, v6)
        if avx < V_NL:
            # low speed: relaxation length x secant/initial slip stiffness in the saturated range
            # (carcass deflection consistent with the force it carries), see docs/vehicle.md
            wv = avx / V_NL
            rx, ry = deflection_ratios(pw, fz, gs, kt, at, v6)
            dk /= wv + (1.0 - wv) * rx
            da /= wv + (1.0 - wv) * ry
        my = rolling_resistance_moment_v(pw, fz, fx, vxw, gam, v6)

        # wheel spin with the brake as a clamped static/kinetic friction torque
        t_other = t_drive - re * fx + my
        tb = t_other + iw * om / par[P_TAU_H]
        if tb > tb_cap:
            tb = tb_cap
        elif tb < -tb_cap:
            tb = -tb_cap
        dx[X_OM + i] = (t_other - tb) / iw
        dx[X_KT + i] = dk
        dx[X_AT + i] = da

        fxb = ci * fx - si * fy
        fyb = si * fx + ci * fy
        sfx += fxb
        sfy += fyb
        mz += xi * fyb - yi * fxb
        if want_out:
            ps = fx * vsx
            pr = -my * om
            p_slip += ps
            p_roll += pr
            p_brake += tb * om
            ke += 0.5 * iw * om * om

            out[O_OM + i] = om
            out[O_KAP + i] = iso_slip_scalar(om, vxw, re)
            out[O_KT + i] = kt
            out[O_ALP + i] = math.atan(at)
            out[O_FX + i] = fx
            out[O_FY + i] = fy
            out[O_FZ + i] = fz
            out[O_MU + i] = mu
            out[O_RE + i] = re
            out[O_VXW + i] = vxw
            out[O_TB + i] = tb
            out[O_PSL + i] = ps

    # body
    cpsi = math.cos(x[X_PSI])
    spsi = math.sin(x[X_PSI])
    dx[X_X] = vx * cpsi - vy * spsi
    dx[X_Y] = vx * spsi + vy * cpsi
    dx[X_PSI] = r
    dx[X_VX] = (sfx - drag) / m - g * math.sin(grade) + vy * r
    dx[X_VY] = sfy / m - vx * r
    dx[X_R] = mz / par[P_IZ]
    dx[X_S] = math.sqrt(vx * vx + vy * vy)

    input_rates(x, u, par, dx)
    dx[X_AXF] = (sfx / m - x[X_AXF]) / par[P_TAU_LT]
    dx[X_AYF] = (sfy / m - x[X_AYF]) / par[P_TAU_LT]

    # outputs
    if not want_out:
        return
    out[O_X] = x[X_X]
    out[O_X + 1] = x[X_Y]
    out[O_X + 2] = x[X_PSI]
    out[O_VX] = vx
    out[O_VX + 1] = vy
    out[O_VX + 2] = r
    out[O_VX + 3] = s_cg
    out[O_AX] = (sfx - drag) / m
    out[O_AY] = sfy / m
    out[O_TM] = t_act0
    out[O_TMT] = tgt0
    out[O_WM] = wm0
    out[O_TC] = tc0
    out[O_DW] = z0
    out[O_TSHL] = td2
    out[O_TSHR] = td3
    out[O_PM] = p_motor
    out[O_PAERO] = drag * vx
    out[O_PROLL] = p_roll
    out[O_PLSD] = p_lsd
    out[O_PDL] = p_dl
    out[O_PBR] = p_brake
    out[O_KE] = ke
    out[O_DRAG] = drag
    out[O_DOWN] = down


@njit(cache=True)
def tire_rows(par):
    """(4, N_COEF) copy of the tire block, one row per wheel."""
    p4 = np.empty((4, N_COEF))
    for i in range(4):
        for j in range(N_COEF):  # element by element: a slice copy compiles its shape checks
            p4[i, j] = par[OFF_TIRE + j]
    return p4


#: :func:`tire_rows` as called from Python (built ahead of time, :mod:`wheelslip.aot`)
tire_rows_entry = ahead("tire_rows", tire_rows, "f8[:, ::1](f8[::1])")


@njit(cache=True)
def rhs_outputs(t, x, u, par):
    """``(dx/dt, outputs)`` at state ``x``: the right-hand side ``f(t, x, u)`` and the recorder
    outputs (:data:`CHANNELS`) in new arrays (allocates its scratch; for tests and analysis)."""
    dx = np.zeros(int(par[P_NX]))
    out = np.zeros(NOUT_MAX)
    rhs_into(t, x, u, par, tire_rows(par), dx, out, np.bool_(True))
    return dx, out


def rhs(t, x, u, par):
    """Pure right-hand side ``dx/dt = f(t, x, u)``."""
    return rhs_outputs(t, x, u, par)[0]


def outputs(t, x, u, par):
    """The recorder outputs (:data:`CHANNELS`) at state ``x``."""
    return rhs_outputs(t, x, u, par)[1]

