"""Each motor of a multi-motor car as its slip controller sees it: the one-motor car whose rear
axle is that motor's drive (:func:`motor_views`).

The slip-control stack (:mod:`wheelslip.control.stack`) is written for one motor driving the
rear axle's two wheels; its exported C and every test hold it there. A car with a motor per
axle or per wheel runs one such stack per motor, each made (and derived, :mod:`.derive`) for
the car its motor drives:

* a rear axle motor: the car itself with that axle's motor, reduction and differential;
* a front axle motor: the car mirrored front to rear (its front axle becomes the "rear": the
  static load, downforce and brake shares, the track and the wheels' inertias swap), with the
  front motor, reduction and differential;
* a wheel motor: its wheel seen twice, as both wheels of a rear axle with twice the reduction,
  half the rotor inertia, twice the carrier inertia at the axle and twice the power and speed
  limits, so that the stack's two-wheel model (each wheel ``g T / 2`` of torque, ``I`` of
  inertia) is exactly the one wheel's (``G T``, ``I_w + G^2 J``); front wheels mirrored as
  above.

What the car shares stays shared (:class:`~wheelslip.control.multi.MultiMotorController`): one
speed estimate from all four wheels, the rear stacks' stability layer for every motor, one
road and one tire model.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..control.config import ControllerConfig, update_config
from ..control.multi import (
    MotorChannel,
    MultiMotorController,
    Split,
    YawLimit,
    motor_shares,
    wheel_pairs,
)
from ..control.stack import ControllerParams, StackParams, controller_from, controller_params
from ..errors import ConfigError
from ..vehicle.layout import MOTOR_NAMES, WHEELS
from ..vehicle.params import OPEN_DIFFERENTIAL, DrivetrainConfig, VehicleConfig


@dataclass(frozen=True)
class MotorView:
    """One motor as its controller sees the car.

    ``wheels``: the plant's wheel indices in the controller's rear slots (RL, RR) and
    ``others`` those in its front slots (FL, FR); ``front``: the motor drives a front wheel
    or axle; ``vehicle``: the one-motor car its controller is made for; ``gear`` and ``count``:
    the real reduction motor to wheel and how many wheels the motor drives (the request split
    turns wheel torque into motor torque with them)."""

    name: str
    wheels: tuple[int, int]
    others: tuple[int, int]
    front: bool
    vehicle: VehicleConfig
    gear: float
    count: int
    regen_only: bool = False


def motor_views(vehicle: VehicleConfig) -> tuple[MotorView, ...]:
    """The views of every motor of ``vehicle``, in the plant's motor order (one for a
    one-motor car: the car itself)."""
    layout = vehicle.drivetrain.layout
    one = vehicle.model_copy(update={"drivetrain": DrivetrainConfig()})
    if layout == "rear-axle-lsd":
        return (MotorView("rear", (2, 3), (0, 1), False, vehicle,
                          vehicle.driveline.gear_ratio, 2),)
    fr = vehicle.drivetrain.front
    assert fr is not None  # the layout's validator requires it
    dl = vehicle.driveline
    if layout == "axle-motors":
        assert fr.halfshaft_stiffness is not None and fr.halfshaft_damping is not None
        front_axle = _mirrored(one).model_copy(update={
            "motor": fr.motor,
            "driveline": dl.model_copy(update={
                "gear_ratio": fr.gear_ratio, "efficiency": fr.efficiency,
                "carrier_inertia": fr.carrier_inertia, "viscous_drag": fr.viscous_drag,
                "halfshaft_stiffness": fr.halfshaft_stiffness,
                "halfshaft_damping": fr.halfshaft_damping}),
            "lsd": fr.lsd or OPEN_DIFFERENTIAL,
        })
        return (MotorView("rear", (2, 3), (0, 1), False, one, dl.gear_ratio, 2),
                MotorView("front", (0, 1), (2, 3), True, front_axle, fr.gear_ratio, 2,
                          fr.regen_only))
    views = []
    for name in MOTOR_NAMES[layout]:  # RL, RR, FL, FR
        i = WHEELS.index(name)
        if i >= 2:
            car = _wheel_motor(one, vehicle.motor, dl.gear_ratio, dl.efficiency,
                               dl.carrier_inertia, dl.viscous_drag)
            views.append(MotorView(name, (i, i), (0, 1), False, car, dl.gear_ratio, 1))
        else:
            car = _wheel_motor(_mirrored(one), fr.motor, fr.gear_ratio, fr.efficiency,
                               fr.carrier_inertia, fr.viscous_drag)
            views.append(MotorView(name, (i, i), (2, 3), True, car, fr.gear_ratio, 1,
                                   fr.regen_only))
    return tuple(views)


def _wheel_motor(car: VehicleConfig, motor, gear: float, eff: float, carrier: float,
                 drag: float) -> VehicleConfig:
    """``car`` with a wheel motor seen as a rear axle of two copies of its wheel (module
    docstring): each copy gets ``2 G T / 2 = G T`` and ``0.5 (J/2 (2G)^2 + 2 c) = G^2 J + c``."""
    return car.model_copy(update={
        "motor": motor.model_copy(update={
            "power_max": 2.0 * motor.power_max, "regen_power_max": 2.0 * motor.regen_power_max,
            "speed_max": 2.0 * motor.speed_max, "regen_fade_speed": 2.0 * motor.regen_fade_speed,
            "inertia": 0.5 * motor.inertia}),
        "driveline": car.driveline.model_copy(update={
            "gear_ratio": 2.0 * gear, "efficiency": eff, "carrier_inertia": 2.0 * carrier,
            "viscous_drag": 0.5 * drag}),
        "lsd": OPEN_DIFFERENTIAL,
    })


def _mirrored(car: VehicleConfig) -> VehicleConfig:
    """``car`` turned front to rear: its front axle's loads, shares, track and wheels are the
    rear's (the steering stays a front-axle input the mirrored car does not model: its
    controller runs without its own stability layer)."""
    bd, ae, br, wh = car.body, car.aero, car.brakes, car.wheels
    return car.model_copy(update={
        "body": bd.model_copy(update={
            "cg_to_front": bd.wheelbase - bd.cg_to_front, "track_front": bd.track_rear,
            "track_rear": bd.track_front, "roll_stiffness_front": 1.0 - bd.roll_stiffness_front}),
        "aero": ae.model_copy(update={"balance_front": 1.0 - ae.balance_front}),
        "brakes": br.model_copy(update={"balance_front": 1.0 - br.balance_front}),
        "wheels": wh.model_copy(update={
            "inertia_front": wh.inertia_rear, "inertia_rear": wh.inertia_front,
            "camber_front": wh.camber_rear, "camber_rear": wh.camber_front}),
    })


@dataclass(frozen=True)
class MotorSetup:
    """One motor of a run resolved: its view, the controller configuration made for its
    one-motor car and the controller's compiled parameters (None: not a built-in)."""

    view: MotorView
    controller: ControllerConfig
    params: ControllerParams | None


@dataclass(frozen=True)
class Coordination:
    """What the coordinator of a multi-motor car's stacks shares, described once for the
    Python controller (:func:`multi_motor_controller`) and the compiled loop: the motors'
    channels, the shared speed estimator as a stack's compiled parameters (the first motor's
    configuration with its estimator on all four wheels: its C library holds
    ``wheelslip_ctrl_speed``), the request split and the yaw limit."""

    name: str
    channels: tuple[MotorChannel, ...]
    speed: ControllerParams
    split: Split
    yaw: YawLimit

    @property
    def shares(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Per motor, its torque per unit of the driver's share, in drive and in regen (N m)."""
        return (motor_shares(self.channels, self.split.front_drive, drive=True),
                motor_shares(self.channels, self.split.front_regen, drive=False))

    @property
    def pairs(self) -> tuple[tuple[int, int], ...]:
        """The left-right pairs of wheel motors whose yaw moment is limited (their indices)."""
        return wheel_pairs(self.channels)

    @property
    def speed_params(self) -> StackParams:
        """The shared estimator's stack parameters (its estimator in the all-wheel mode)."""
        p = self.speed.params
        assert isinstance(p, StackParams)
        return p


def coordination(motors: tuple[MotorSetup, ...]) -> Coordination:
    """The :class:`Coordination` of a multi-motor car's resolved motors (a
    :class:`~.resolve.RunSetup`'s ``motors``, :func:`~.resolve.motor_setups`): ConfigError
    unless every motor runs a built-in stack."""
    params = [p for m in motors if (p := m.params) is not None]
    if len(params) < len(motors):
        raise ConfigError("controller: a car with more than one motor runs a built-in stack "
                          "per motor; expected one of mpc-esc, mpc, pid-smc, pid, none")
    first = motors[0].controller
    name = params[0].name
    speed_cfg = update_config(first, {"estimator": {"enabled": True, "driven_wheels": "all"}})
    # the motors' own structure (their estimator off, its all-wheel code in): one C library
    speed = controller_params("pid" if name == "none" else name, speed_cfg)
    sc = first.split
    yaw = YawLimit(sc.yaw_limit, sc.yaw_rate_tolerance, sc.yaw_rate_band, first.model.wheelbase,
                   first.stability.understeer_gradient)
    return Coordination(name, tuple(_channel(m) for m in motors), speed,
                        Split(sc.front_drive, sc.front_regen), yaw)


def multi_motor_controller(motors: tuple[MotorSetup, ...]) -> MultiMotorController:
    """The Python controller of a multi-motor car's resolved motors: each motor's stack and
    the coordinator (:func:`coordination`)."""
    c = coordination(motors)
    stacks = [controller_from(m.params) for m in motors if m.params is not None]
    return MultiMotorController(c.name, stacks, c.channels, c.speed_params, c.split, c.yaw)


def _channel(m: MotorSetup) -> MotorChannel:
    v = m.view
    return MotorChannel(v.name, v.wheels, v.others, v.front, v.gear, v.count,
                        m.controller.limits.torque_max, -m.controller.limits.torque_min,
                        v.regen_only)
