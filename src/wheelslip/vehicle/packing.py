"""Filling the plant's parameter vector ``par`` (layout in :mod:`.layout`) from the configuration:
the vehicle block, the tire's packed coefficients, the divergence bounds of the state, the road."""

from __future__ import annotations

import numpy as np

from ..tire.coefficients import N_COEF
from . import layout as LY
from .params import GRAVITY, OPEN_DIFFERENTIAL, FrontDriveConfig, VehicleConfig
from .road import RoadConfig


def state_bounds(vehicle: VehicleConfig) -> np.ndarray:
    """Generous physical range of each state (absolute value), the divergence criterion; the
    whole bounds block (:data:`~.layout.NX_MAX` long; states a layout lacks are never read)."""
    b = np.full(LY.NX_MAX, 1e12)
    b[LY.X_VX] = 150.0
    b[LY.X_VY] = 60.0
    b[LY.X_R] = 15.0
    b[LY.X_OM : LY.X_OM + 4] = 1500.0  # ~500 m/s at the tread
    b[LY.X_KT : LY.X_KT + 8] = 1e4
    b[LY.X_WM] = 2.0 * vehicle.motor.speed_max
    b[LY.X_THL : LY.X_THR + 1] = 1.0  # rad of half-shaft twist
    b[LY.X_TM] = 2.0 * max(vehicle.motor.torque_max, vehicle.motor.regen_torque_max)
    b[LY.X_BR] = 2.0
    b[LY.X_AXF : LY.X_AYF + 1] = 100.0
    dt, front = vehicle.drivetrain, vehicle.drivetrain.front
    if front is not None:
        fm = front.motor
        t_front = 2.0 * max(fm.torque_max, fm.regen_torque_max)
        if dt.layout == "axle-motors":
            b[LY.X_WM2] = 2.0 * fm.speed_max
            b[LY.X_THL2 : LY.X_THR2 + 1] = 1.0
            b[LY.X_TM2] = t_front
        else:
            b[LY.X_TMW : LY.X_TMW + 2] = b[LY.X_TM]
            b[LY.X_TMW + 2 : LY.X_TMW + 4] = t_front
    return b


def _pack_motor(v: np.ndarray, m: int, motor, gear: float, eff: float, carrier: float,
                drag: float, *, kind: int, wheel: int, x_tm: int, x_wm: int = -1,
                x_th: int = -1, shafts: tuple[float, float] = (0.0, 0.0), lsd=None,
                drive: bool = True, out: int = -1, out_lsd: int = -1, dt: float = 1.0) -> None:
    """Motor ``m``'s block of ``v`` (layout :data:`~.layout.N_MOTOR`)."""
    o = LY.OFF_MOTOR + m * LY.N_MOTOR
    v[o + LY.M_TMAX] = motor.torque_max if drive else 0.0
    v[o + LY.M_PMAX] = motor.power_max
    v[o + LY.M_TREG] = motor.regen_torque_max
    v[o + LY.M_PREG] = motor.regen_power_max
    v[o + LY.M_WFADE] = motor.regen_fade_speed
    v[o + LY.M_TAU] = motor.time_constant
    v[o + LY.M_JEQ] = motor.inertia + carrier / gear**2
    v[o + LY.M_G] = gear
    v[o + LY.M_ETA] = eff
    v[o + LY.M_BV] = drag
    v[o + LY.M_WMAX] = motor.speed_max
    v[o + LY.M_KSH], v[o + LY.M_CSH] = shafts
    if lsd is not None:
        v[o + LY.M_PRE] = lsd.preload
        v[o + LY.M_RAMP_D] = lsd.ramp_drive
        v[o + LY.M_RAMP_C] = lsd.ramp_coast
        v[o + LY.M_W0] = lsd.smoothing_speed
    v[o + LY.M_KIND] = kind
    v[o + LY.M_WHEEL] = wheel
    v[o + LY.M_XTM] = x_tm
    v[o + LY.M_XWM] = x_wm
    v[o + LY.M_XTH] = x_th
    v[o + LY.M_U] = LY.motor_input(m)
    v[o + LY.M_ND] = motor_delay_steps(motor.delay, dt)
    v[o + LY.M_OUT] = out
    v[o + LY.M_OLSD] = out_lsd


def motor_delay_steps(delay: float, dt: float) -> int:
    """A motor's transport delay in integration steps (rounded; the plant checks it is a
    multiple of ``dt``)."""
    return int(round(delay / dt))


def _pack_drivetrain(v: np.ndarray, vehicle: VehicleConfig, dt: float) -> None:
    """The motor blocks of ``vehicle``'s layout, and where their recorder channels go."""
    layout = vehicle.drivetrain.layout
    names = LY.MOTOR_NAMES[layout]
    extra = LY.extra_channels(layout)
    v[LY.P_LAYOUT] = LY.LAYOUTS.index(layout)
    v[LY.P_NMOT] = len(names)
    v[LY.P_NX] = LY.NX_OF[LY.LAYOUTS.index(layout)]
    v[LY.P_ODRV] = LY.NOUT + extra.index("drive_torque_FL") if extra else -1

    def out(name: str) -> int:
        return LY.NOUT + extra.index(f"motor_torque_{name}") if extra else -1

    mo, dl, ls = vehicle.motor, vehicle.driveline, vehicle.lsd
    rear = (mo, dl.gear_ratio, dl.efficiency, dl.carrier_inertia, dl.viscous_drag)
    front: FrontDriveConfig | None = vehicle.drivetrain.front
    if layout != "in-wheel":
        _pack_motor(v, 0, *rear, kind=LY.KIND_AXLE, wheel=2, x_tm=LY.X_TM, x_wm=LY.X_WM,
                    x_th=LY.X_THL, shafts=(dl.halfshaft_stiffness, dl.halfshaft_damping),
                    lsd=ls, out=out("rear"), dt=dt)
        if layout == "axle-motors":
            assert front is not None and front.halfshaft_stiffness is not None
            assert front.halfshaft_damping is not None
            _pack_motor(v, 1, front.motor, front.gear_ratio, front.efficiency,
                        front.carrier_inertia, front.viscous_drag, kind=LY.KIND_AXLE, wheel=0,
                        x_tm=LY.X_TM2, x_wm=LY.X_WM2, x_th=LY.X_THL2,
                        shafts=(front.halfshaft_stiffness, front.halfshaft_damping),
                        lsd=front.lsd or OPEN_DIFFERENTIAL, drive=not front.regen_only,
                        out=out("front"), out_lsd=LY.NOUT + extra.index("lsd_torque_front"),
                        dt=dt)
        return
    assert front is not None
    fr = (front.motor, front.gear_ratio, front.efficiency, front.carrier_inertia,
          front.viscous_drag)
    for m, name in enumerate(names):  # RL, RR, FL, FR
        wheel = LY.WHEELS.index(name)
        _pack_motor(v, m, *(rear if wheel >= 2 else fr), kind=LY.KIND_WHEEL, wheel=wheel,
                    x_tm=LY.X_TMW + m, drive=wheel >= 2 or not front.regen_only,
                    out=out(name), dt=dt)


def pack_vehicle(vehicle: VehicleConfig, dt: float = 1.0) -> np.ndarray:
    """The vehicle block of ``par`` (length N_VEH): body, aero, brakes, wheels, then the motor
    blocks of the drivetrain layout (``dt``: the integration step, s, that the motors'
    transport delays are counted in)."""
    bd, ae, br, wh = vehicle.body, vehicle.aero, vehicle.brakes, vehicle.wheels
    v = np.zeros(LY.N_VEH)
    v[LY.P_M] = bd.mass
    v[LY.P_IZ] = bd.yaw_inertia
    v[LY.P_A] = bd.cg_to_front
    v[LY.P_B] = bd.cg_to_rear
    v[LY.P_H] = bd.cg_height
    v[LY.P_TF] = bd.track_front
    v[LY.P_TR] = bd.track_rear
    v[LY.P_CHI] = bd.roll_stiffness_front
    v[LY.P_TAU_LT] = bd.load_transfer_time_constant
    v[LY.P_KDRAG] = 0.5 * ae.air_density * ae.drag_area
    v[LY.P_KDOWN] = 0.5 * ae.air_density * ae.downforce_area
    v[LY.P_ABAL] = ae.balance_front
    v[LY.P_TBMAX] = br.torque_max
    v[LY.P_TBBAL] = br.balance_front
    v[LY.P_TAU_B] = br.time_constant
    v[LY.P_TAU_H] = br.hold_time_constant
    v[LY.P_IWF] = wh.inertia_front
    v[LY.P_IWR] = wh.inertia_rear
    v[LY.P_GAMF] = wh.camber_front
    v[LY.P_GAMR] = wh.camber_rear
    v[LY.P_GRAV] = GRAVITY
    _pack_drivetrain(v, vehicle, dt)
    return v


def pack_parameters(
    vehicle: VehicleConfig, tire_packed: np.ndarray, road: RoadConfig, dt: float = 1.0
) -> np.ndarray:
    """``par`` = vehicle block | tire coefficients | state bounds | road."""
    tp = np.asarray(tire_packed, dtype=np.float64)
    if tp.shape != (N_COEF,):
        raise ValueError(f"tire coefficients: expected shape ({N_COEF},), got {tp.shape}")
    return np.concatenate([pack_vehicle(vehicle, dt), tp, state_bounds(vehicle), road.packed()])

