"""Filling the plant's parameter vector ``par`` (layout in :mod:`.layout`) from the configuration:
the vehicle block, the tire's packed coefficients, the divergence bounds of the state, the road."""

from __future__ import annotations

import numpy as np

from ..tire.coefficients import (
    N_COEF,
)
from .layout import (
    N_VEH,
    NX,
    P_A,
    P_ABAL,
    P_B,
    P_BV,
    P_CHI,
    P_CSH,
    P_ETA,
    P_G,
    P_GAMF,
    P_GAMR,
    P_GRAV,
    P_H,
    P_IWF,
    P_IWR,
    P_IZ,
    P_JEQ,
    P_KDOWN,
    P_KDRAG,
    P_KSH,
    P_M,
    P_PMAX,
    P_PRE,
    P_PREG,
    P_RAMP_C,
    P_RAMP_D,
    P_TAU_B,
    P_TAU_H,
    P_TAU_LT,
    P_TAU_M,
    P_TBBAL,
    P_TBMAX,
    P_TF,
    P_TMAX,
    P_TR,
    P_TREG,
    P_W0,
    P_WFADE,
    P_WMAX,
    X_AXF,
    X_AYF,
    X_BR,
    X_KT,
    X_OM,
    X_R,
    X_THL,
    X_THR,
    X_TM,
    X_VX,
    X_VY,
    X_WM,
)
from .params import GRAVITY, VehicleConfig
from .road import RoadConfig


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

