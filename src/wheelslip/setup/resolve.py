"""Describe a run once: a configuration and a manoeuvre resolved into what the simulation and
the C export take, so that nothing downstream derives from the car again.

:func:`resolve` scales the manoeuvre to the car's top speed, applies the manoeuvre's settings
to the configuration (on the paper's scheme for a paper stack, :mod:`.stacks`), reads the tire,
resolves the plant (:class:`~wheelslip.vehicle.plant.PlantParams`: packed parameters, delays in
samples, the sensors), builds the controller configuration for the car
(:func:`controller_config_for`) and compiles the run's built-in controller from it
(:class:`~wheelslip.control.stack.ControllerParams`, which the Python stack and the C library
take); :func:`make_controller` is the front door's controller, the one :func:`wheelslip.simulate`
runs for the same configuration.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..config import config_hash, deep_merge, validate
from ..control.config import ControllerConfig, update_config
from ..control.stack import CONTROLLER_NAMES, ControllerParams, controller_params
from ..control.stack import make_controller as make_stack
from ..errors import ConfigError, ControllerError
from ..scenarios import Scenario, TorqueLimits, get_scenario
from ..vehicle.params import VehicleConfig, top_speed
from ..vehicle.plant import PlantParams, plant_params
from ..vehicle.road import RoadConfig
from .config import Config, load_config, scenario_config
from .derive import (
    CORNERING_FIELDS,
    cornering_model,
    derived_overrides,
    effective_wheel_inertia,
    nested,
    set_paths,
    static_rear_wheel_load,
    understeer_gradient,
)
from .motors import MotorSetup, motor_views, multi_motor_controller
from .stacks import STACK_NAMES, stack_for


@dataclass(frozen=True)
class RunSetup:
    """A run described once.

    Attributes
    ----------
    config : Config
        The configuration with the manoeuvre's settings applied (the run's record: its hash,
        seed and faults).
    scenario : Scenario
        The manoeuvre, its speeds scaled to the car's top speed where it asks for more.
    road : RoadConfig
        The road the plant drives on (the configuration's ``[road]`` or the manoeuvre's).
    tire : the tire model of ``config``.
    controller : ControllerConfig
        Every controller the run builds takes this (Python stack and C export alike).
    plant : PlantParams
        The plant resolved: packed parameters, delays in samples, the sensors.
    limits : TorqueLimits
        The motor torque the driver's pedal maps onto.
    params : ControllerParams or None
        The run's built-in controller compiled from ``controller`` (the Python stack and the C
        library take it; ``params.name`` is the built-in a paper stack runs); None for a
        controller that is no built-in (``fmu:...``, an object).
    """

    config: Config
    scenario: Scenario
    road: RoadConfig
    tire: Any
    controller: ControllerConfig
    plant: PlantParams
    limits: TorqueLimits
    params: ControllerParams | None = None
    #: a multi-motor car's motors, each with its view and its controller's parameters
    #: (:mod:`.motors`); empty for a one-motor car
    motors: tuple[MotorSetup, ...] = ()


def resolve(config: Config | None, scenario: str | Scenario,
            controller: str | None = None) -> RunSetup:
    """``config`` (default: the package's car) and ``scenario`` (a name or a Scenario) resolved
    for one run of ``controller``: a stack name (:data:`~.stacks.STACK_NAMES`) compiles its
    built-in controller's parameters, on the paper's scheme for a paper stack; for any other
    controller none are compiled."""
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    cfg = config if config is not None else default_config()
    if controller is not None:
        controller, cfg = stack_for(controller, cfg)
    sc = sc.within(top_speed(cfg.vehicle))
    cfg = scenario_config(cfg, sc)
    road = cfg.road if cfg.road is not None else validate(RoadConfig, sc.road, "road")
    tire = tire_for(cfg)
    v = cfg.vehicle
    _warn_ecu_radius(v, tire)
    plant = plant_params(v, tire, road, ts=cfg.simulation.ts, dt=cfg.simulation.dt)
    limits = TorqueLimits(drive=v.motor.torque_max, regen=v.motor.regen_torque_max)
    if v.drivetrain.layout != "rear-axle-lsd":
        motors = motor_setups(cfg, tire, controller)
        return RunSetup(cfg, sc, road, tire, motors[0].controller, plant, limits, None, motors)
    ccfg = controller_config_for(cfg, tire)
    params = compiled_params(controller, ccfg) if controller in CONTROLLER_NAMES else None
    return RunSetup(cfg, sc, road, tire, ccfg, plant, limits, params)


#: ECU wheel radius off the tire's rolling radius by more than this share gets a warning (-).
RADIUS_TOLERANCE = 0.02


def _warn_ecu_radius(vehicle: VehicleConfig, tire) -> None:
    """Warn when ``[vehicle.sensors] wheel_radius`` (the ECU's one radius) is far from the rear
    tire's effective rolling radius at its static load and 30 m/s: every speed the ECU computes
    is then off by that share (a new tire file needs a new radius)."""
    fz = static_rear_wheel_load(vehicle)
    r_ecu = vehicle.sensors.wheel_radius
    re = float(tire.effective_rolling_radius(fz, 30.0 / r_ecu))
    if re > 0.0 and abs(r_ecu / re - 1.0) > RADIUS_TOLERANCE:  # (re <= 0: a broken tire, whose
        # run fails with its own message)
        warnings.warn(
            f"[vehicle.sensors] wheel_radius = {r_ecu:.4g} m is "
            f"{100 * (r_ecu / re - 1):+.1f} % off the tire's rolling radius {re:.4g} m (rear "
            f"static load, 30 m/s): expected within {100 * RADIUS_TOLERANCE:.0f} %; the ECU's "
            "speeds are off by as much",
            stacklevel=3,
        )


#: (controller, controller configuration hash) -> its compiled parameters: a run of a
#: configuration seen before (a sweep's, a tuning's) skips ``compile_params``
_compiled: dict[tuple[str, str], ControllerParams] = {}


#: What every motor's stack runs without, and why: the coordinator's shared speed estimate
#: replaces each stack's own; the fault checks read both wheels of an axle, which a wheel
#: motor's view (its wheel twice) and the driven front wheels of every view do not give. (The
#: estimator's all-wheel mode, unused while it is off, gives every stack the code of the
#: coordinator's estimator: one C library serves both.)
VIEW_SETTINGS = {"estimator": {"enabled": False, "driven_wheels": "all"},
                 "diagnosis": {"enabled": False}}
#: ... and a front motor's: the stability layer (the rear stacks' holds it) and the load
#: model of the radius (a front axle unloads under a_x where the mirrored car's "rear" loads).
FRONT_SETTINGS = {"stability": {"enabled": False}, "model": {"load_radius": False}}


def motor_setups(cfg: Config, tire, controller: str | None) -> tuple[MotorSetup, ...]:
    """Each motor of ``cfg``'s car with its controller made for its one-motor car
    (:func:`~.resolve.controller_config_for`, the car's own ``[controller]`` settings over the
    derived ones) and compiled for ``controller`` when it is a built-in stack."""
    out = []
    user = cfg.controller.model_dump(exclude_unset=True)
    if "understeer_gradient" not in (user.get("stability") or {}):
        # the car's own, measured on the whole car (a motor's one-motor car corners otherwise)
        k_us, _ = understeer_gradient(cfg, tire)
        user = deep_merge(user, {"stability": {"understeer_gradient": k_us}})
    car_cfg = cfg.model_copy(update={"controller": validate(ControllerConfig, user,
                                                                "controller")})
    own_model = set(user.get("model") or {})
    for view in motor_views(cfg.vehicle):
        own = car_cfg.model_copy(update={"vehicle": view.vehicle})
        settings = deep_merge(VIEW_SETTINGS, FRONT_SETTINGS) if view.front else VIEW_SETTINGS
        if not view.front and not own_model & CORNERING_FIELDS:
            # the sideslip the shared speed estimate predicts with (the first rear stack's)
            settings = deep_merge(settings, nested(cornering_model(view.vehicle, tire)))
        ccfg = update_config(controller_config_for(own, tire), settings)
        params = (compiled_params(controller, ccfg) if controller in CONTROLLER_NAMES
                  else None)
        out.append(MotorSetup(view, ccfg, params))
    return tuple(out)


def compiled_params(name: str, ccfg: ControllerConfig) -> ControllerParams:
    """:func:`~wheelslip.control.stack.controller_params`, remembered per configuration (the
    parameters are shared: nothing writes to them)."""
    key = (name, config_hash(ccfg))
    cp = _compiled.get(key)
    if cp is None:
        if len(_compiled) >= 256:
            _compiled.clear()
        cp = _compiled[key] = controller_params(name, ccfg)
    return cp


def controller_config_for(cfg: Config, tire=None) -> ControllerConfig:
    """The controller configuration for the car: the prediction model and torque limits taken
    from it and the fields that follow the car and tire derived from them
    (:mod:`.derive`), except where the user (or the manoeuvre) set a field. A car with more
    than one motor has a controller per motor (:func:`motor_setups`): ConfigError."""
    v = cfg.vehicle
    if v.drivetrain.layout != "rear-axle-lsd":
        raise ConfigError(
            f"vehicle.drivetrain.layout: {v.drivetrain.layout!r} has a controller per motor "
            "under a coordinator (simulate, export-c); the FMU takes a one-motor car "
            "('rear-axle-lsd')")
    from_car = {
        "model": {
            "Ts": cfg.simulation.ts,
            "gear_ratio": v.driveline.gear_ratio,
            "wheel_inertia": effective_wheel_inertia(v),
            "wheel_radius": v.sensors.wheel_radius,
            "mass": v.body.mass,
            "wheelbase": v.body.wheelbase,
            "cg_to_rear": v.body.cg_to_rear,
            "actuator_delay": v.motor.delay,
            "actuator_time_constant": v.motor.time_constant,
            "measurement_delay": v.sensors.wheel_speed_delay,
        },
        "limits": {"torque_max": v.motor.torque_max, "torque_min": -v.motor.regen_torque_max,
                   "power_max": v.motor.power_max, "regen_power_max": v.motor.regen_power_max},
    }
    user = cfg.controller.model_dump(exclude_unset=True)
    tire = tire if tire is not None else tire_for(cfg)
    from_car = deep_merge(from_car, derived_overrides(cfg, tire, skip=set_paths(user)))
    merged = deep_merge(cfg.controller.model_dump(), deep_merge(from_car, user))
    return validate(ControllerConfig, merged, "controller")


def multi_motor_for(cfg: Config, name: str):
    """The controller simulate runs on ``cfg``'s car with more than one motor: the built-in
    stack ``name`` per motor under the coordinator (ConfigError for any other name)."""
    return multi_motor_controller(motor_setups(cfg, tire_for(cfg), name))


def make_controller(name: str, config: Config | ControllerConfig | dict | None = None):
    """Controller ``name`` (``mpc-esc``, ``mpc``, ``pid-smc``, ``pid``, ``none``, or a paper
    stack: ``mpc-esc-paper``, ``mpc-paper``, :mod:`.stacks`) for a car.

    ``config``: a :class:`Config` (the controller is made for its car, as
    :func:`wheelslip.simulate` makes it: on a car with more than one motor its coordinator of
    a stack per motor, :func:`~.motors.multi_motor_controller`), ``None`` (the package's car), or a
    :class:`~wheelslip.control.config.ControllerConfig` or a (partial) dict of one, taken as
    it is (no car: the model and limits are its own; a paper stack's scheme over it).
    """
    if config is None:
        config = default_config()
    if not isinstance(config, Config | ControllerConfig | dict):
        raise ConfigError(f"config: expected a Config, a ControllerConfig or a dict, got "
                          f"{type(config).__name__}")
    if name not in STACK_NAMES:
        raise ControllerError(f"controller name: expected one of {STACK_NAMES}, got {name!r}")
    name, config = stack_for(name, config)
    if isinstance(config, Config):
        if config.vehicle.drivetrain.layout != "rear-axle-lsd":
            return multi_motor_for(config, name)
        return make_stack(name, controller_config_for(config))
    return make_stack(name, config)


_default: list[Config] = []


def default_config() -> Config:
    """The package's car, tire and controller defaults (read once per process)."""
    if not _default:
        _default.append(load_config())
    return _default[0]


_tires: dict[tuple, object] = {}


def tire_for(cfg: Config):
    """``cfg.make_tire()``, remembered per tire section, base directory and tire file state
    (path, size, modification time): reading a .tir file is a third of a short run's set-up."""
    f = cfg.tire.file
    stamp = None
    if f:
        p = Path(f) if Path(f).is_absolute() else Path(cfg.base_dir) / f
        try:
            st = p.stat()
            stamp = (str(p.resolve()), st.st_size, st.st_mtime_ns)
        except OSError:
            return cfg.make_tire()  # its own error message
    key = (cfg.tire.model_dump_json(), cfg.base_dir if f else None, stamp)
    tire = _tires.get(key)
    if tire is None:
        if len(_tires) > 64:
            _tires.clear()
        tire = _tires[key] = cfg.make_tire()
    return tire
