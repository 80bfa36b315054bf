"""Vehicle parameters: strict pydantic models of the ``[vehicle]`` TOML sections (SI units).

The package default car is ``wheelslip/data/default_car.toml``; :func:`load_vehicle_config`
deep-merges a user file and/or a dict of overrides onto it and validates the result once.
Invalid values raise a one-line :class:`~wheelslip.errors.ConfigError` naming the dotted field,
e.g. ``my_car.toml: vehicle.body.mass: expected a number > 0, got -1.0``.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, model_validator

from ..config import HASH_NEUTRAL, StrictModel, deep_merge, read_toml, validate
from ..errors import ConfigError

#: Gravitational acceleration (m/s^2).
GRAVITY = 9.81


def _pos(desc: str, **kw: Any) -> Any:
    return Field(gt=0.0, description=desc, allow_inf_nan=False, **kw)


def _nonneg(desc: str, **kw: Any) -> Any:
    return Field(ge=0.0, description=desc, allow_inf_nan=False, **kw)


def _frac(desc: str, **kw: Any) -> Any:
    return Field(ge=0.0, le=1.0, description=desc, allow_inf_nan=False, **kw)


class BodyConfig(StrictModel):
    """``[body]``: rigid body, geometry and load-transfer model."""

    mass: float = _pos("total mass including driver (kg)")
    yaw_inertia: float = _pos("yaw moment of inertia about the CoG (kg m^2)")
    wheelbase: float = _pos("wheelbase L (m)")
    cg_to_front: float = _pos("CoG to front axle distance a (m), 0 < a < L")
    cg_height: float = _nonneg("CoG height above ground h (m)")
    track_front: float = _pos("front track width (m)")
    track_rear: float = _pos("rear track width (m)")
    roll_stiffness_front: float = _frac(
        "front share of the lateral load transfer (roll-stiffness distribution) (-)"
    )
    load_transfer_time_constant: float = _pos(
        "time constant of the first-order filter on the accelerations used for load transfer (s)"
    )

    @model_validator(mode="after")
    def _cg_inside(self) -> BodyConfig:
        if not self.cg_to_front < self.wheelbase:
            raise ValueError(
                f"cg_to_front must be < wheelbase ({self.wheelbase} m), got {self.cg_to_front}"
            )
        return self

    @property
    def cg_to_rear(self) -> float:
        """CoG to rear axle distance b = L - a (m)."""
        return self.wheelbase - self.cg_to_front


class AeroConfig(StrictModel):
    """``[aero]``: drag and downforce (no wind)."""

    air_density: float = _pos("air density rho (kg/m^3)")
    drag_area: float = _nonneg("drag coefficient times frontal area Cd A (m^2)")
    downforce_area: float = _nonneg("downforce (negative lift) coefficient times area Cl A (m^2)")
    balance_front: float = _frac("front share of the downforce (aero balance) (-)")


class MotorConfig(StrictModel):
    """``[motor]``: the single traction motor and its inverter."""

    torque_max: float = _pos("peak drive torque (N m)")
    power_max: float = _pos("peak drive power (W)")
    regen_torque_max: float = _nonneg("peak regenerative torque magnitude (N m)")
    regen_power_max: float = _nonneg("peak regenerative power magnitude (W)")
    regen_fade_speed: float = _nonneg(
        "motor speed below which the regenerative torque limit fades linearly to zero (rad/s)"
    )
    time_constant: float = _pos("first-order torque response time constant (s)")
    delay: float = _nonneg("transport delay of the torque command (s), a multiple of dt")
    inertia: float = _pos("rotor inertia (kg m^2)")
    speed_max: float = _pos(
        "maximum motor speed (rad/s): the drive torque fades to 0 over its last 3 % (rev limiter)"
    )


class DrivelineConfig(StrictModel):
    """``[driveline]``: single-speed gearbox, differential carrier and half shafts."""

    gear_ratio: float = _pos("motor to differential-carrier reduction (-)")
    efficiency: float = Field(
        gt=0.0, le=1.0, description="gearbox efficiency (-)", allow_inf_nan=False
    )
    carrier_inertia: float = _nonneg(
        "gearbox output, crown wheel and carrier inertia at the carrier (kg m^2)"
    )
    viscous_drag: float = _nonneg("viscous spin loss at the motor shaft (N m s/rad)")
    halfshaft_stiffness: float = _pos("torsional stiffness of one half shaft (N m/rad)")
    halfshaft_damping: float = _pos("torsional damping of one half shaft (N m s/rad)")


class LsdConfig(StrictModel):
    """``[lsd]``: plate limited-slip differential, preload plus torque-sensing ramps.

    Locking (difference) torque ``T_lock = preload + ramp |T_in|`` with ``ramp = ramp_drive``
    for positive input torque and ``ramp_coast`` otherwise; torque bias ratio
    ``(1 + ramp)/(1 - ramp)`` when slipping without preload.
    """

    preload: float = _nonneg("locking torque at zero input torque (N m, left-right difference)")
    ramp_drive: float = Field(
        ge=0.0, lt=1.0, description="locking torque per input torque, drive side (-)"
    )
    ramp_coast: float = Field(
        ge=0.0, lt=1.0, description="locking torque per input torque, coast side (-)"
    )
    smoothing_speed: float = _pos(
        "side-gear speed difference w0 of the smooth friction law tanh(dw/w0) (rad/s)"
    )


class BrakesConfig(StrictModel):
    """``[brakes]``: hydraulic friction brakes on all four wheels."""

    torque_max: float = _pos("total brake torque of the four wheels at full pedal (N m)")
    balance_front: float = _frac("front share of the hydraulic brake torque (-)")
    time_constant: float = _pos("first-order hydraulic pressure response time constant (s)")
    hold_time_constant: float = _pos(
        "time constant with which the static-friction clamp stops a braked wheel (s), >= 2 dt"
    )


class WheelsConfig(StrictModel):
    """``[wheels]``: rotating inertias and static camber."""

    inertia_front: float = _pos("front wheel + tire + hub + disc spin inertia (kg m^2)")
    inertia_rear: float = _pos("rear wheel + tire + hub + disc + outer CV spin inertia (kg m^2)")
    camber_front: float = Field(
        0.0,
        ge=-0.2,
        le=0.2,
        description="front-left ISO inclination (rad), right mirrored",
    )
    camber_rear: float = Field(
        0.0,
        ge=-0.2,
        le=0.2,
        description="rear-left ISO inclination (rad), right mirrored",
    )


class SensorsConfig(StrictModel):
    """``[sensors]``: ECU sensors, sampled every controller period."""

    wheel_radius: float = _pos("fixed radius used to turn wheel speeds into speeds and slip (m)")
    wheel_speed_delay: float = _nonneg("wheel-speed delay (s), a multiple of Ts")
    wheel_speed_noise: float = _nonneg("wheel-speed noise standard deviation (rad/s)")
    wheel_speed_quantisation: float = _nonneg("wheel-speed resolution (rad/s), 0 = none")
    imu_delay: float = _nonneg("accelerometer and yaw-rate delay (s), a multiple of Ts")
    accel_noise: float = _nonneg("accelerometer noise standard deviation (m/s^2)")
    yaw_rate_noise: float = _nonneg("yaw-rate noise standard deviation (rad/s)")
    # hash-neutral at their defaults: a car without the sensor keeps its hashes (sweep seeds)
    ground_speed: bool = Field(
        False, strict=True, description="a ground-speed sensor (optical or GNSS) gives the ECU "
        "vx at the centre of gravity", json_schema_extra=HASH_NEUTRAL,
    )
    ground_speed_noise: float = _nonneg("ground-speed noise standard deviation (m/s)",
                                        default=0.02, json_schema_extra=HASH_NEUTRAL)
    ground_speed_delay: float = _nonneg("ground-speed delay (s), a multiple of Ts", default=0.0,
                                        json_schema_extra=HASH_NEUTRAL)


class FrontDriveConfig(StrictModel):
    """``[drivetrain.front]``: the front drive of a multi-motor layout. With ``axle-motors`` the
    front axle's motor, reduction, differential and half shafts; with ``in-wheel`` the motor and
    reduction of each front wheel (rigidly coupled: its inertia through the reduction adds to
    the wheel's)."""

    motor: MotorConfig
    gear_ratio: float = _pos("motor to carrier (axle) or to wheel (in-wheel) reduction (-)")
    efficiency: float = Field(
        gt=0.0, le=1.0, description="reduction efficiency (-)", allow_inf_nan=False
    )
    carrier_inertia: float = _nonneg(
        "reduction output (and differential carrier) inertia at its output (kg m^2)", default=0.0
    )
    viscous_drag: float = _nonneg("viscous spin loss at the motor shaft (N m s/rad)", default=0.0)
    halfshaft_stiffness: float | None = Field(
        None, gt=0.0, allow_inf_nan=False,
        description="axle-motors: torsional stiffness of one front half shaft (N m/rad)",
    )
    halfshaft_damping: float | None = Field(
        None, gt=0.0, allow_inf_nan=False,
        description="axle-motors: torsional damping of one front half shaft (N m s/rad)",
    )
    lsd: LsdConfig | None = Field(
        None, description="axle-motors: the front differential (none: an open differential)"
    )
    regen_only: bool = Field(False, description="the front motor(s) only regenerate")


#: The front differential when ``[drivetrain.front]`` names none: open (no locking torque).
OPEN_DIFFERENTIAL = LsdConfig(preload=0.0, ramp_drive=0.0, ramp_coast=0.0, smoothing_speed=0.5)


class DrivetrainConfig(StrictModel):
    """``[drivetrain]``: how the motors drive the wheels.

    ``rear-axle-lsd`` (default): one motor, single-speed reduction and limited-slip differential
    on the rear axle (``[motor]``, ``[driveline]``, ``[lsd]``). ``axle-motors``: that rear axle
    plus a front axle with its own motor and differential (``[drivetrain.front]``).
    ``in-wheel``: a motor at each wheel, the rear ones as ``[motor]`` with ``[driveline]``'s
    gear ratio, efficiency, carrier inertia and viscous drag (its half shafts and ``[lsd]`` are
    not used), the front ones as ``[drivetrain.front]``.
    """

    layout: Literal["rear-axle-lsd", "axle-motors", "in-wheel"] = Field(
        "rear-axle-lsd", description="drivetrain layout"
    )
    front: FrontDriveConfig | None = None

    @model_validator(mode="after")
    def _front_as_layout_needs(self) -> DrivetrainConfig:
        if self.layout == "rear-axle-lsd":
            if self.front is not None:
                raise ValueError("front: the rear-axle-lsd layout has no front drive; "
                                 "expected no [drivetrain.front] (or layout axle-motors/in-wheel)")
        elif self.front is None:
            raise ValueError(f"front: the {self.layout} layout needs [drivetrain.front] "
                             "(its motor and reduction)")
        elif self.layout == "axle-motors":
            for key in ("halfshaft_stiffness", "halfshaft_damping"):
                if getattr(self.front, key) is None:
                    raise ValueError(f"front.{key}: expected a number > 0 for the axle-motors "
                                     "layout, got none")
        return self


class VehicleConfig(StrictModel):
    """The whole car (``[vehicle]`` of a run configuration)."""

    name: str = "car"
    body: BodyConfig
    aero: AeroConfig
    motor: MotorConfig
    driveline: DrivelineConfig
    lsd: LsdConfig
    brakes: BrakesConfig
    wheels: WheelsConfig
    sensors: SensorsConfig
    #: hash-neutral at its default: a one-motor car's hashes (provenance, sweep seeds) stay
    drivetrain: DrivetrainConfig = Field(DrivetrainConfig(), json_schema_extra=HASH_NEUTRAL)


def default_car_path() -> Path:
    """Path of the package's default car TOML."""
    return Path(str(resources.files("wheelslip") / "data" / "default_car.toml"))


def load_vehicle_config(
    path: str | Path | None = None, overrides: dict[str, Any] | None = None,
    source: str = "", prefix: str = "",
) -> VehicleConfig:
    """The default car deep-merged with a TOML file (``path``) and then with ``overrides``.

    A file may hold the sections at top level or under ``[vehicle]``. Raises ConfigError (one
    line, dotted field name after ``prefix``, e.g. ``vehicle.``; ``source`` names the file) on
    unknown keys or invalid values.
    """
    data = read_toml(default_car_path())
    if path is not None:
        user = read_toml(path)
        if "vehicle" in user and isinstance(user["vehicle"], dict):
            if len(user) > 1:
                raise ConfigError(f"{path}: expected only [vehicle], got {sorted(user)}")
            user = user["vehicle"]
        data = deep_merge(data, user)
        source = str(path)
    if overrides:
        if not isinstance(overrides, dict):
            raise ConfigError(f"vehicle overrides: expected a dict, got {type(overrides).__name__}")
        data = deep_merge(data, overrides)
    return validate(VehicleConfig, data, source, prefix=prefix)


#: Rolling-resistance coefficient the top-speed estimate assumes (-): a race slick's 0.010-0.015
#: plus bearing and brake drag, on the high side so the estimate is one the car reaches.
TOP_SPEED_ROLLING = 0.015


def top_speed(vehicle: VehicleConfig) -> float:
    """The car's top speed on a level road (m/s): its motors' speed limit at the ECU's wheel
    radius (the lowest of them), or, if lower, the speed at which the drive power of every
    motor at the wheels equals the drag and rolling resistance (a manoeuvre asking for more
    would never reach its speed)."""
    dl, fr = vehicle.driveline, vehicle.drivetrain.front
    r = vehicle.sensors.wheel_radius
    drives = [(vehicle.motor, dl.gear_ratio, dl.efficiency, _motors_per_axle(vehicle))]
    if fr is not None:
        drives.append((fr.motor, fr.gear_ratio, fr.efficiency,
                       0 if fr.regen_only else _motors_per_axle(vehicle)))
    v_limit = min(m.speed_max * r / g for m, g, _, _ in drives)
    power = sum(n * m.power_max * eff for m, _, eff, n in drives)  # W at the wheels
    if power <= 0.0:
        return v_limit
    ae = vehicle.aero
    k_drag = 0.5 * ae.air_density * ae.drag_area  # N / (m/s)^2
    roll = TOP_SPEED_ROLLING * vehicle.body.mass * GRAVITY  # N
    # the balance power = v (roll + k v^2) is a cubic with one positive root
    roots = np.roots([k_drag, 0.0, roll, -power])
    v_power = min(float(r.real) for r in roots if abs(r.imag) < 1e-9 and r.real > 0.0)
    return min(v_limit, v_power)


def _motors_per_axle(vehicle: VehicleConfig) -> int:
    """How many motors drive a driven axle: 2 in-wheel, else 1."""
    return 2 if vehicle.drivetrain.layout == "in-wheel" else 1
