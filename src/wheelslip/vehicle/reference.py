"""Plain-numpy reference of the plant's right-hand side (the tests compare the numba one to it).

Written independently of :mod:`.dynamics`: vectorised over the four wheels, parameters read from
the pydantic models (not the packed vector), the LSD's implicit side-gear speed solved with
:func:`scipy.optimize.brentq`. The scalar MF 5.2 kernels are called through their pure-Python
``py_func``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from ..slip import V_EPS
from ..tire import kernel as K
from ..tire.coefficients import FNOMIN, LFZO, LMUX, LMUY, PDX1, PDX2, PDY1, PDY2
from . import driveline as DL
from . import dynamics as D
from . import layout as LY
from .params import GRAVITY, LsdConfig, VehicleConfig
from .road import RoadConfig


def _mu(road: RoadConfig, t: float, s: np.ndarray, side: np.ndarray) -> np.ndarray:
    out = np.empty(4)
    base = (road.mu if road.mu_left is None else road.mu_left,
            road.mu if road.mu_right is None else road.mu_right)

    def ramp(z: float, length: float) -> float:
        if length > 0.0:
            return float(np.clip(z / length, 0.0, 1.0))
        return 1.0 if z >= 0.0 else 0.0

    for i in range(4):
        m = base[side[i]]
        for at, ml, mr in road.time_steps:
            m += ((ml, mr)[side[i]] - m) * ramp(t - at, road.time_ramp)
        for at, ml, mr in road.distance_steps:
            m += ((ml, mr)[side[i]] - m) * ramp(s[i] - at, road.distance_ramp)
        out[i] = m
    return out


OPEN = LsdConfig(preload=0.0, ramp_drive=0.0, ramp_coast=0.0, smoothing_speed=0.5)


def _motor(mo, eff: float, wm: float, tm: float, cmd: float, drive: bool = True
           ) -> tuple[float, float, float]:
    """(target, actual, at the reduction) torques of motor ``mo`` at speed ``wm``, lag state
    ``tm``, command ``cmd``; a regen-only motor has no drive torque."""
    fade = np.clip(wm / mo.regen_fade_speed, 0, 1) if mo.regen_fade_speed > 0 else 1.0
    rev = np.clip((mo.speed_max - wm) / (DL.REV_LIMIT_BAND * mo.speed_max), 0, 1)
    tgt = float(np.clip(cmd, -mo.regen_torque_max * fade, (mo.torque_max if drive else 0.0) * rev))
    aw = max(abs(wm), 1.0)
    t_act = float(np.clip(tm, -mo.regen_power_max / aw, mo.power_max / aw))
    t_eff = t_act * eff if t_act >= 0 else t_act / eff
    return tgt, t_act, t_eff


def _differential(k: float, c: float, ls, wc: float, tw: np.ndarray, om_l: float, om_r: float):
    """Compliant shafts, massless side gears, LSD friction tanh law: (shaft torques L, R; side
    gear speeds; input torque) at carrier speed ``wc``."""
    t_in = k * tw.sum() + c * (2 * wc - om_l - om_r)
    t_lock = ls.preload + (ls.ramp_drive if t_in >= 0 else ls.ramp_coast) * abs(t_in)
    w0 = ls.smoothing_speed
    rhs_b = c * (om_l - om_r) - k * (tw[0] - tw[1])

    def f(z: float) -> float:
        return c * z + t_lock * np.tanh(z / w0) - rhs_b

    span = (abs(rhs_b) + t_lock) / c + 1.0
    z = 0.0 if rhs_b == 0.0 else brentq(f, -span, span, xtol=1e-15, rtol=1e-15, maxiter=500)
    w_side = wc + np.array([0.5, -0.5]) * z
    return k * tw + c * (w_side - np.array([om_l, om_r])), w_side, t_in


def rhs_reference(
    t: float, x: np.ndarray, u: np.ndarray, vehicle: VehicleConfig, tire_packed: np.ndarray,
    road: RoadConfig,
) -> tuple[np.ndarray, dict[str, np.ndarray | float]]:
    """``(dx/dt, outputs)`` with the same state/input layout as :func:`dynamics.rhs` (``x`` of
    the car's drivetrain layout, ``u`` of length :data:`~.layout.NU` or 3 for one motor)."""
    bd, ae, mo, dl, ls, br, wh = (
        vehicle.body, vehicle.aero, vehicle.motor, vehicle.driveline, vehicle.lsd,
        vehicle.brakes, vehicle.wheels,
    )
    m, a, b, h, ell = bd.mass, bd.cg_to_front, bd.cg_to_rear, bd.cg_height, bd.wheelbase
    g = GRAVITY
    th = road.grade
    vx, vy, r = x[LY.X_VX], x[LY.X_VY], x[LY.X_R]
    om = x[LY.X_OM : LY.X_OM + 4]
    kt = x[LY.X_KT : LY.X_KT + 4]
    at = x[LY.X_AT : LY.X_AT + 4]
    delta = np.array([u[2], u[2], 0.0, 0.0])
    xi = np.array([a, a, -b, -b])
    yi = np.array([bd.track_front, -bd.track_front, bd.track_rear, -bd.track_rear]) / 2
    side = np.array([0, 1, 0, 1])
    front = np.array([True, True, False, False])

    q = 0.5 * ae.air_density
    drag = q * ae.drag_area * vx * abs(vx)
    down = q * ae.downforce_area * vx**2
    axle_static = m * g * np.cos(th) * np.array([b, b, a, a]) / ell / 2
    axle_aero = down * np.array([ae.balance_front] * 2 + [1 - ae.balance_front] * 2) / 2
    long_tr = m * h * x[LY.X_AXF] / ell / 2 * np.array([-1, -1, 1, 1])
    chi = np.array([bd.roll_stiffness_front] * 2 + [1 - bd.roll_stiffness_front] * 2)
    track = np.array([bd.track_front] * 2 + [bd.track_rear] * 2)
    lat_tr = chi * m * h * x[LY.X_AYF] / track * np.array([-1, 1, -1, 1])
    fz = np.maximum(axle_static + axle_aero + long_tr + lat_tr, 0.0)

    # drivetrain: each motor's torque toward the wheels it drives, its state rates
    dx = np.zeros(len(x))
    t_drive = np.zeros(4)
    j_add = np.zeros(4)
    names = LY.MOTOR_NAMES[vehicle.drivetrain.layout]
    fr = vehicle.drivetrain.front
    t_sh = np.zeros(2)
    t_act0 = 0.0
    for j, name in enumerate(names):
        cmd = u[LY.motor_input(j)]
        is_front = name in ("front", "FL", "FR")
        if is_front:  # [drivetrain.front]; the rear drive is [motor] with [driveline]
            assert fr is not None
            mot, G, eff, carrier, spin = (fr.motor, fr.gear_ratio, fr.efficiency,
                                          fr.carrier_inertia, fr.viscous_drag)
            drive = not fr.regen_only
        else:
            mot, G, eff, carrier, spin = (mo, dl.gear_ratio, dl.efficiency, dl.carrier_inertia,
                                          dl.viscous_drag)
            drive = True
        j_eq = mot.inertia + carrier / G**2
        if name in ("rear", "front"):  # an axle through a differential and two shafts
            x_wm, x_th, x_tm, il = ((LY.X_WM2, LY.X_THL2, LY.X_TM2, 0) if is_front
                                    else (LY.X_WM, LY.X_THL, LY.X_TM, 2))
            wm = x[x_wm]
            tgt, t_act, t_eff = _motor(mot, eff, wm, x[x_tm], cmd, drive)
            if is_front:
                assert fr is not None and fr.halfshaft_stiffness and fr.halfshaft_damping  # mypy
                k, c, lsd = fr.halfshaft_stiffness, fr.halfshaft_damping, fr.lsd or OPEN
            else:
                k, c, lsd = dl.halfshaft_stiffness, dl.halfshaft_damping, ls
            tw = x[[x_th, x_th + 1]]
            t_pair, w_side, t_in = _differential(k, c, lsd, wm / G, tw, om[il], om[il + 1])
            t_drive[il : il + 2] = t_pair
            dx[x_wm] = (t_eff - t_in / G - spin * wm) / j_eq
            dx[x_th] = w_side[0] - om[il]
            dx[x_th + 1] = w_side[1] - om[il + 1]
            if not is_front:
                t_sh = t_pair
        else:  # a wheel motor, rigid through its reduction
            i = LY.WHEELS.index(name)
            x_tm = LY.X_TMW + j
            wm = G * om[i]
            tgt, t_act, t_eff = _motor(mot, eff, wm, x[x_tm], cmd, drive)
            t_drive[i] = G * (t_eff - spin * wm)
            j_add[i] = G**2 * j_eq
            if i >= 2:
                t_sh[i - 2] = t_drive[i]
        dx[x_tm] = (tgt - x[x_tm]) / mot.time_constant
        if j == 0:
            t_act0 = t_act

    # tires
    p = np.array(tire_packed, dtype=float)
    mu = _mu(road, t, x[LY.X_S] + xi, side)
    vcx = vx - r * yi
    vcy = vy + r * xi
    vxw = np.cos(delta) * vcx + np.sin(delta) * vcy
    vyw = -np.sin(delta) * vcx + np.cos(delta) * vcy
    gam = np.where(front, wh.camber_front, wh.camber_rear)
    fx = np.empty(4)
    fy = np.empty(4)
    re = np.empty(4)
    my = np.empty(4)
    dk = np.empty(4)
    da = np.empty(4)
    for i in range(4):
        pi = p.copy()
        K.apply_road_friction.py_func(pi, p, mu[i])
        re[i] = K.effective_rolling_radius.py_func(pi, fz[i], om[i])
        vsx = vxw[i] - om[i] * re[i]
        sgn = 1.0 if side[i] == 0 else -1.0  # right wheels: mirror image of the tire
        fxi, fyi = K.low_speed_forces.py_func(
            pi, fz[i], kt[i], sgn * at[i], gam[i], abs(vxw[i]), vsx, sgn * vyw[i]
        )
        fx[i], fy[i] = fxi, sgn * fyi
        my[i] = K.rolling_resistance_moment.py_func(pi, fz[i], fx[i], vxw[i], gam[i])
        sk, sa = K.relaxation_lengths.py_func(pi, fz[i], gam[i])
        if abs(vxw[i]) < D.V_NL and fz[i] > 0:
            kx0, ky0 = K.slip_stiffnesses.py_func(pi, fz[i], gam[i])
            fz0 = pi[FNOMIN] * pi[LFZO]
            dfz = (fz[i] - fz0) / fz0
            lim_x = abs((pi[PDX1] + pi[PDX2] * dfz) * pi[LMUX]) * fz[i] / abs(kx0)
            lim_y = abs((pi[PDY1] + pi[PDY2] * dfz) * pi[LMUY]) * fz[i] / abs(ky0)
            rx = min(1.0, max(D.R_MIN, (lim_x / abs(kt[i])) ** 2)) if kt[i] != 0 else 1.0
            ry = min(1.0, max(D.R_MIN, (lim_y / abs(at[i])) ** 2)) if at[i] != 0 else 1.0
            wv = abs(vxw[i]) / D.V_NL
            sk *= wv + (1 - wv) * rx
            sa *= wv + (1 - wv) * ry
        dk[i] = (-vsx - abs(vxw[i]) * kt[i]) / sk
        da[i] = (vyw[i] - abs(vxw[i]) * at[i]) / sa

    iw = np.where(front, wh.inertia_front, wh.inertia_rear) + j_add
    share = np.where(front, br.balance_front, 1 - br.balance_front) / 2
    cap = max(x[LY.X_BR], 0.0) * br.torque_max * share
    t_other = t_drive - re * fx + my
    tb = np.clip(t_other + iw * om / br.hold_time_constant, -cap, cap)
    fxb = np.cos(delta) * fx - np.sin(delta) * fy
    fyb = np.sin(delta) * fx + np.cos(delta) * fy

    psi = x[LY.X_PSI]
    dx[LY.X_X] = vx * np.cos(psi) - vy * np.sin(psi)
    dx[LY.X_Y] = vx * np.sin(psi) + vy * np.cos(psi)
    dx[LY.X_PSI] = r
    dx[LY.X_VX] = (fxb.sum() - drag) / m - g * np.sin(th) + vy * r
    dx[LY.X_VY] = fyb.sum() / m - vx * r
    dx[LY.X_R] = np.sum(xi * fyb - yi * fxb) / bd.yaw_inertia
    dx[LY.X_S] = np.hypot(vx, vy)
    dx[LY.X_OM : LY.X_OM + 4] = (t_other - tb) / iw
    dx[LY.X_KT : LY.X_KT + 4] = dk
    dx[LY.X_AT : LY.X_AT + 4] = da
    dx[LY.X_BR] = (np.clip(u[1], 0, 1) - x[LY.X_BR]) / br.time_constant
    dx[LY.X_AXF] = (fxb.sum() / m - x[LY.X_AXF]) / bd.load_transfer_time_constant
    dx[LY.X_AYF] = (fyb.sum() / m - x[LY.X_AYF]) / bd.load_transfer_time_constant
    outs = {
        "fx": fx, "fy": fy, "fz": fz, "mu": mu, "re": re, "brake_torque": tb,
        "kappa": (om * re - vxw) / np.maximum(np.abs(vxw), V_EPS),
        "shaft_torque": t_sh, "lsd_torque": 0.5 * (t_sh[0] - t_sh[1]), "motor_torque": t_act0,
        "ax": (fxb.sum() - drag) / m, "ay": fyb.sum() / m,
    }
    return dx, outs
