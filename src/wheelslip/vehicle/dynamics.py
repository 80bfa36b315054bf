"""Equations of motion of the car: a pure numba right-hand side ``rhs(t, x, u, par)`` and the
fixed-step RK4 integrator the :class:`~wheelslip.vehicle.plant.Plant` calls once per controller
period. The equations are written out in ``docs/vehicle.md``; :mod:`.reference` is an independent
plain-numpy formulation of the same right-hand side that the tests compare against.

Conventions: ISO-W axes (x forward, y left, z up), wheels ordered FL, FR, RL, RR, SI units.

``par`` is one float64 vector: the vehicle block (indices ``P_*``), the tire block (the tire's
packed Magic Formula coefficients, MF 5.2 or 6.x, at ``OFF_TIRE``), the divergence bounds of the
state (at ``OFF_BOUNDS``) and the packed road (at ``OFF_ROAD``, variable length). Build it with
:func:`pack_parameters`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import jit_cache
from ..slip import V_EPS
from ..tire.coefficients import FNOMIN, LFZO, LMUX, LMUY, N_COEF, PDX1, PDX2, PDY1, PDY2
from ..tire.kernel import (
    apply_road_friction,
    effective_rolling_radius_v,
    is_mf6,
    low_speed_forces_v,
    rolling_resistance_moment_v,
    slip_stiffnesses,
    transient_slip_rates_v,
)
from .params import GRAVITY, VehicleConfig
from .road import R_GRADE, RoadConfig, road_mu

jit_cache.install()  # numba's cache follows this module's imports (before anything compiles)

WHEELS = ("FL", "FR", "RL", "RR")

# ---------------------------------------------------------------- state layout
X_X, X_Y, X_PSI, X_VX, X_VY, X_R, X_S = 0, 1, 2, 3, 4, 5, 6
X_OM = 7  # 4 wheel spin speeds (rad/s)
X_KT = 11  # 4 transient longitudinal slips kappa' (-)
X_AT = 15  # 4 transient lateral slips alpha' = tan(alpha) (-)
X_WM = 19  # motor speed (rad/s)
X_THL, X_THR = 20, 21  # half-shaft twist angles, left and right (rad)
X_TM = 22  # motor torque (output of the first-order lag) (N m)
X_BR = 23  # hydraulic brake pressure as a fraction of full pedal (-)
X_AXF, X_AYF = 24, 25  # filtered tire-force accelerations for load transfer (m/s^2)
NX = 26

STATE_NAMES: tuple[str, ...] = (
    ("x", "y", "yaw", "vx", "vy", "yaw_rate", "distance")
    + tuple(f"omega_{w}" for w in WHEELS)
    + tuple(f"kappa_t_{w}" for w in WHEELS)
    + tuple(f"alpha_t_{w}" for w in WHEELS)
    + (
        "motor_speed",
        "twist_RL",
        "twist_RR",
        "motor_torque",
        "brake_pressure",
        "ax_filt",
        "ay_filt",
    )
)

#: Fraction of ``speed_max`` over which the drive torque limit fades to zero (rev limiter).
REV_LIMIT_BAND = 0.03

# ---------------------------------------------------------------- parameter layout
(
    P_M, P_IZ, P_A, P_B, P_H, P_TF, P_TR, P_CHI, P_TAU_LT,
    P_KDRAG, P_KDOWN, P_ABAL,
    P_TMAX, P_PMAX, P_TREG, P_PREG, P_WFADE, P_TAU_M, P_JEQ, P_G, P_ETA, P_BV,
    P_KSH, P_CSH, P_PRE, P_RAMP_D, P_RAMP_C, P_W0,
    P_TBMAX, P_TBBAL, P_TAU_B, P_TAU_H,
    P_IWF, P_IWR, P_GAMF, P_GAMR, P_GRAV, P_WMAX,
) = range(38)
N_VEH = 38
OFF_TIRE = N_VEH
OFF_BOUNDS = OFF_TIRE + N_COEF
OFF_ROAD = OFF_BOUNDS + NX

# ---------------------------------------------------------------- outputs (recorder channels)
_PER_WHEEL = (
    "omega", "kappa", "kappa_t", "alpha", "fx", "fy", "fz", "mu", "re", "vx_wheel",
    "brake_torque", "power_slip",
)
CHANNELS: tuple[str, ...] = (
    ("x", "y", "yaw", "vx", "vy", "yaw_rate", "distance", "ax", "ay")
    + tuple(f"{q}_{w}" for q in _PER_WHEEL for w in WHEELS)
    + (
        "motor_torque",
        "motor_torque_target",
        "motor_speed",
        "lsd_torque",
        "lsd_speed_diff",
        "shaft_torque_RL",
        "shaft_torque_RR",
        "power_motor",
        "power_aero",
        "power_roll",
        "power_lsd",
        "power_driveline",
        "power_brake",
        "kinetic_energy",
        "drag",
        "downforce",
    )
)
# offsets of the output blocks
O_X, O_VX, O_AX, O_AY = 0, 3, 7, 8
O_WHEEL = 9
(O_OM, O_KAP, O_KT, O_ALP, O_FX, O_FY, O_FZ, O_MU, O_RE, O_VXW, O_TB, O_PSL) = (
    O_WHEEL + 4 * i for i in range(len(_PER_WHEEL))
)
O_REST = O_WHEEL + 4 * len(_PER_WHEEL)
(
    O_TM, O_TMT, O_WM, O_TC, O_DW, O_TSHL, O_TSHR, O_PM, O_PAERO, O_PROLL, O_PLSD, O_PDL,
    O_PBR, O_KE, O_DRAG, O_DOWN,
) = range(O_REST, O_REST + 16)
NOUT = O_REST + 16
assert NOUT == len(CHANNELS)

#: Number of inputs ``u`` = (motor torque command after the transport delay (N m),
#: brake pedal 0..1 (-), steering angle of the front wheels (rad)).
NU = 3


def state_bounds(vehicle: VehicleConfig) -> np.ndarray:
    """Generous physical range of each state (absolute value), the divergence criterion."""
    b = np.full(NX, 1e12)
    b[X_VX] = 150.0
    b[X_VY] = 60.0
    b[X_R] = 15.0
    b[X_OM : X_OM + 4] = 1500.0  # ~500 m/s at the tread
    b[X_KT : X_KT + 8] = 1e4
    b[X_WM] = 2.0 * vehicle.motor.speed_max
    b[X_THL : X_THR + 1] = 1.0  # rad of half-shaft twist
    b[X_TM] = 2.0 * max(vehicle.motor.torque_max, vehicle.motor.regen_torque_max)
    b[X_BR] = 2.0
    b[X_AXF : X_AYF + 1] = 100.0
    return b


def pack_vehicle(vehicle: VehicleConfig) -> np.ndarray:
    """The vehicle block of ``par`` (length N_VEH)."""
    bd, ae, mo, dl, ls, br, wh = (
        vehicle.body, vehicle.aero, vehicle.motor, vehicle.driveline, vehicle.lsd,
        vehicle.brakes, vehicle.wheels,
    )
    v = np.zeros(N_VEH)
    v[P_M] = bd.mass
    v[P_IZ] = bd.yaw_inertia
    v[P_A] = bd.cg_to_front
    v[P_B] = bd.cg_to_rear
    v[P_H] = bd.cg_height
    v[P_TF] = bd.track_front
    v[P_TR] = bd.track_rear
    v[P_CHI] = bd.roll_stiffness_front
    v[P_TAU_LT] = bd.load_transfer_time_constant
    v[P_KDRAG] = 0.5 * ae.air_density * ae.drag_area
    v[P_KDOWN] = 0.5 * ae.air_density * ae.downforce_area
    v[P_ABAL] = ae.balance_front
    v[P_TMAX] = mo.torque_max
    v[P_PMAX] = mo.power_max
    v[P_TREG] = mo.regen_torque_max
    v[P_PREG] = mo.regen_power_max
    v[P_WFADE] = mo.regen_fade_speed
    v[P_TAU_M] = mo.time_constant
    v[P_JEQ] = mo.inertia + dl.carrier_inertia / dl.gear_ratio**2
    v[P_G] = dl.gear_ratio
    v[P_ETA] = dl.efficiency
    v[P_BV] = dl.viscous_drag
    v[P_KSH] = dl.halfshaft_stiffness
    v[P_CSH] = dl.halfshaft_damping
    v[P_PRE] = ls.preload
    v[P_RAMP_D] = ls.ramp_drive
    v[P_RAMP_C] = ls.ramp_coast
    v[P_W0] = ls.smoothing_speed
    v[P_TBMAX] = br.torque_max
    v[P_TBBAL] = br.balance_front
    v[P_TAU_B] = br.time_constant
    v[P_TAU_H] = br.hold_time_constant
    v[P_IWF] = wh.inertia_front
    v[P_IWR] = wh.inertia_rear
    v[P_GAMF] = wh.camber_front
    v[P_GAMR] = wh.camber_rear
    v[P_GRAV] = GRAVITY
    v[P_WMAX] = mo.speed_max
    return v


def pack_parameters(
    vehicle: VehicleConfig, tire_packed: np.ndarray, road: RoadConfig
) -> np.ndarray:
    """``par`` = vehicle block | tire coefficients | state bounds | road."""
    tp = np.asarray(tire_packed, dtype=np.float64)
    if tp.shape != (N_COEF,):
        raise ValueError(f"tire coefficients: expected shape ({N_COEF},), got {tp.shape}")
    return np.concatenate([pack_vehicle(vehicle), tp, state_bounds(vehicle), road.packed()])


#: Below this wheel speed (m/s) the relaxation lengths shrink with the secant slip stiffness.
V_NL = 5.0
#: Floor of the secant/initial slip-stiffness ratio (-).
R_MIN = 1e-3


# ---------------------------------------------------------------- building blocks
@njit(cache=True)
def deflection_ratios(p, fz, gamma, kappa_t, alpha_t):
    """Relaxation-length factors ``clip((s_lim / |s|)^2, R_MIN, 1)`` per direction, with
    ``s_lim = D / |K|`` the slip at which the linear force ``K s`` reaches the peak ``D = mu Fz``
    (MF peak factor at this load, road-scaled). Squared so that releasing a saturated transient
    slip at standstill moves the contact by about the carcass deflection at the friction limit,
    ``sigma s_lim``, and not more (see docs/vehicle.md)."""
    if fz <= 0.0:
        return 1.0, 1.0
    kx0, ky0 = slip_stiffnesses(p, fz, gamma)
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


@njit(cache=True)
def iso_slip_scalar(omega, vx, radius):
    """ISO-W slip ``(omega r - vx)/max(|vx|, V_EPS)``: the scalar twin of
    :func:`wheelslip.slip.iso_slip` (a test checks they agree)."""
    return (omega * radius - vx) / max(abs(vx), V_EPS)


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


@njit(cache=True)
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


@njit(cache=True)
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


# ---------------------------------------------------------------- right-hand side
@njit(cache=True)
def rhs_into(t, x, u, par, p4, dx, out, want_out=True):
    """Right-hand side ``dx = f(t, x, u)`` written into ``dx``; with ``want_out`` ``out`` gets
    the outputs (:data:`CHANNELS`) at this state (the RK4 stages skip them; ``dx`` is the same
    either way). ``p4`` is a (4, N_COEF) scratch holding one tire coefficient row per wheel
    (LMUX, LMUY set here to tire value x road mu)."""
    _rhs(t, x, u, par, p4, dx, out, want_out, math.cos(u[2]), math.sin(u[2]))


@njit(cache=True)
def _rhs(t, x, u, par, p4, dx, out, want_out, cd, sd):
    """:func:`rhs_into` with the cosine and sine of the steering angle ``u[2]`` given (constant
    over a period). The tire's Magic Formula version is read once here: the wheel loop runs the
    tire kernel's straight-line code of that version (``*_v`` functions with a constant ``v6``)."""
    if is_mf6(p4[0]):
        _rhs_into_v(t, x, u, par, p4, dx, out, True, want_out, cd, sd)
    else:
        _rhs_into_v(t, x, u, par, p4, dx, out, False, want_out, cd, sd)


@njit(cache=True, forceinline=True)
def _rhs_into_v(t, x, u, par, p4, dx, out, v6, want_out, cd, sd):
    """The right-hand side of tire version ``v6`` (a constant); ``want_out``: write ``out``."""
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

    # driveline
    wm = x[X_WM]
    tgt, t_act, t_eff = motor_torques(par, wm, x[X_TM], u[0])
    t_shl, t_shr, t_in, d_t, z = lsd_torques(par, wm, x[X_THL], x[X_THR], x[X_OM + 2], x[X_OM + 3])
    wc = wm / par[P_G]
    w_sl = wc + 0.5 * z
    w_sr = wc - 0.5 * z

    brk = max(x[X_BR], 0.0)
    sfx = 0.0
    sfy = 0.0
    mz = 0.0
    p_slip = 0.0
    p_roll = 0.0
    p_brake = 0.0
    ke = 0.0
    if want_out:
        ke = 0.5 * m * (vx * vx + vy * vy) + 0.5 * par[P_IZ] * r * r + 0.5 * par[P_JEQ] * wm * wm
    s_cg = x[X_S]
    for i in range(4):
        front = i < 2
        left = i % 2 == 0
        xi = a if front else -bb
        yi = (0.5 * par[P_TF] if front else 0.5 * par[P_TR]) * (1.0 if left else -1.0)
        if front:
            fz = fz_f + (-dlat_f if left else dlat_f)
            ci, si = cd, sd
            gam = par[P_GAMF]
            iw = par[P_IWF]
            t_drive = 0.0
            tb_cap = brk * par[P_TBMAX] * par[P_TBBAL] * 0.5
        else:
            fz = fz_r + (-dlat_r if left else dlat_r)
            ci, si = 1.0, 0.0
            gam = par[P_GAMR]
            iw = par[P_IWR]
            t_drive = t_shl if left else t_shr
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
        if left:
            fx, fy = low_speed_forces_v(pw, fz, kt, at, gam, avx, vsx, vyw, v6)
        else:  # right wheels carry the mirror image of the (left-side) tire
            fx, fy = low_speed_forces_v(pw, fz, kt, -at, gam, avx, vsx, -vyw, v6)
            fy = -fy
        dk, da = transient_slip_rates_v(pw, fz, gam, kt, at, vsx, vyw, vxw, v6)
        if avx < V_NL:
            # low speed: relaxation length x secant/initial slip stiffness in the saturated range
            # (carcass deflection consistent with the force it carries), see docs/vehicle.md
            wv = avx / V_NL
            rx, ry = deflection_ratios(pw, fz, gam, kt, at)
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

    # driveline
    dx[X_WM] = (t_eff - t_in / par[P_G] - par[P_BV] * wm) / par[P_JEQ]
    dx[X_THL] = w_sl - x[X_OM + 2]
    dx[X_THR] = w_sr - x[X_OM + 3]
    dx[X_TM] = (tgt - x[X_TM]) / par[P_TAU_M]
    pedal = min(max(u[1], 0.0), 1.0)
    dx[X_BR] = (pedal - x[X_BR]) / par[P_TAU_B]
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
    out[O_TM] = t_act
    out[O_TMT] = tgt
    out[O_WM] = wm
    out[O_TC] = 0.5 * d_t
    out[O_DW] = z
    out[O_TSHL] = t_shl
    out[O_TSHR] = t_shr
    out[O_PM] = t_act * wm
    out[O_PAERO] = drag * vx
    out[O_PROLL] = p_roll
    out[O_PLSD] = -0.5 * d_t * z
    csh = par[P_CSH]
    out[O_PDL] = (
        (t_act - t_eff) * wm
        + par[P_BV] * wm * wm
        + csh * (w_sl - x[X_OM + 2]) ** 2
        + csh * (w_sr - x[X_OM + 3]) ** 2
    )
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


@njit(cache=True)
def rhs_outputs(t, x, u, par):
    """``(dx/dt, outputs)`` at state ``x``: the right-hand side ``f(t, x, u)`` and the recorder
    outputs (:data:`CHANNELS`) in new arrays (allocates its scratch; for tests and analysis)."""
    dx = np.empty(NX)
    out = np.empty(NOUT)
    rhs_into(t, x, u, par, tire_rows(par), dx, out, np.bool_(True))
    return dx, out


def rhs(t, x, u, par):
    """Pure right-hand side ``dx/dt = f(t, x, u)``."""
    return rhs_outputs(t, x, u, par)[0]


def outputs(t, x, u, par):
    """The recorder outputs (:data:`CHANNELS`) at state ``x``."""
    return rhs_outputs(t, x, u, par)[1]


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
