"""Fixed-step closed-loop runner: driver -> controller (zero-order hold at Ts) -> plant -> recorder.

The plant integrates with its own fixed step ``dt`` inside each controller period ``Ts``; the ratio
is checked by the plant. One controller call per period, as on the ECU.

Two loops give the same numbers: the compiled loop (:mod:`.compiled`: driver, exported C
controller, plant, sensors and recorder in one numba function) and the Python loop
(:func:`_python_loop`, the readable reference, and the loop of user-written controllers and
drivers). ``simulate(loop=...)`` chooses; see :func:`_compiled_setup`.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import __version__
from ..config import config_hash, deep_merge, validate
from ..control.base import Controller
from ..control.config import ControllerConfig
from ..control.stack import CONTROLLER_NAMES, make_controller
from ..errors import CodegenError, ConfigError
from ..scenarios import Scenario, TorqueLimits, get_scenario
from ..signals import PlantInput
from ..vehicle.params import GRAVITY, top_speed
from ..vehicle.plant import Plant
from ..vehicle.road import RoadConfig
from .compiled import run_loop
from .config import Config, load_config, scenario_config
from .derive import derived_overrides, effective_wheel_inertia
from .result import SimResult

#: Channels recorded from the ECU side each period (measurement, driver, controller).
ECU_CHANNELS = (
    "meas_omega_FL",
    "meas_omega_FR",
    "meas_omega_RL",
    "meas_omega_RR",
    "meas_ax",
    "meas_ay",
    "meas_yaw_rate",
    "vx_est",
    "torque_request",
    "brake_pedal",
    "steering",
    "motor_torque_cmd",
    "ctrl_active",
    "kappa_ref",
)


def controller_config_for(cfg: Config) -> ControllerConfig:
    """The controller configuration for the car: the prediction model and torque limits taken
    from it and the fields that follow the car and tire derived from them
    (:mod:`.derive`), except where the user (or the manoeuvre) set a field."""
    v = cfg.vehicle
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
    from_car = deep_merge(from_car, derived_overrides(cfg, _tire(cfg)))
    user = cfg.controller.model_dump(exclude_unset=True)
    merged = deep_merge(cfg.controller.model_dump(), deep_merge(from_car, user))
    return validate(ControllerConfig, merged, "controller")


def build_plant(cfg: Config, scenario: Scenario) -> Plant:
    """The plant for ``scenario``: the configured car and tire on the scenario's road (a
    ``[road]`` section of the configuration replaces the scenario's)."""
    road = cfg.road if cfg.road is not None else validate(RoadConfig, scenario.road, "road")
    tire = _tire(cfg)
    _warn_ecu_radius(cfg, tire)
    return Plant(cfg.vehicle, tire, road, ts=cfg.simulation.ts, dt=cfg.simulation.dt)


#: ECU wheel radius off the tire's rolling radius by more than this share gets a warning (-).
RADIUS_TOLERANCE = 0.02


def _warn_ecu_radius(cfg: Config, tire) -> None:
    """Warn when ``[vehicle.sensors] wheel_radius`` (the ECU's one radius) is far from the rear
    tire's effective rolling radius at its static load and 30 m/s: every speed the ECU computes
    is then off by that share (a new tire file needs a new radius)."""
    v = cfg.vehicle
    fz = 0.5 * v.body.mass * GRAVITY * v.body.cg_to_front / v.body.wheelbase
    r_ecu = v.sensors.wheel_radius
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


_tires: dict[tuple, object] = {}


def _tire(cfg: Config):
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


_default: list[Config] = []


def _default_config() -> Config:
    """The package defaults (read once per process; used only inside :func:`simulate`)."""
    if not _default:
        _default.append(load_config())
    return _default[0]


def build_controller(cfg: Config, name: str):
    """Controller ``name`` configured for the car."""
    return make_controller(name, controller_config_for(cfg))


LOOPS = ("auto", "compiled", "python")
#: A configuration's C controller is built once it has run this many periods (100 s) in the
#: process: building takes ~0.2 s, and the compiled loop saves ~12 us a period, so the build pays
#: for itself on the next such stretch. A tuner trying each configuration once or twice in 14 s
#: runs never builds (it would be slower); a library already on disk is always used.
BUILD_PERIODS = 20_000
_periods_run: dict[tuple[str, str], int] = {}


@dataclass(frozen=True)
class RunSpec:
    """What to run: scenario, controller name, seed, and optional duration override (s)."""

    scenario: str
    controller: str = "none"
    seed: int = 0
    duration: float | None = None


def simulate(
    scenario: str | Scenario,
    *,
    controller: str = "none",
    config: Config | None = None,
    seed: int | None = None,
    duration: float | None = None,
    progress: Callable[[float], None] | None = None,
    controller_obj: Controller | None = None,
    loop: str = "auto",
) -> SimResult:
    """Run one scenario in closed loop and return the recorded :class:`SimResult`.

    Parameters
    ----------
    scenario : name in the registry or a Scenario.
    controller : ``mpc-esc``, ``mpc``, ``pid-smc``, ``pid`` or ``none`` (driver's request).
    config : full configuration; default: the package's car, tire and controller defaults.
    seed : sensor-noise seed; default ``config.simulation.seed``.
    duration : override of the scenario's duration (s).
    progress : called with the completed fraction (0..1) about a hundred times during the run.
    controller_obj : a controller instance (``reset()``, ``step()``, ``diagnostics``) used instead
        of building ``controller``, e.g. the compiled C controller of :mod:`wheelslip.codegen`;
        its ``name`` attribute, if any, is recorded as the controller (the Python loop runs it).
    loop : ``auto`` (the compiled loop where it can run, see :func:`_compiled_setup`), ``compiled``
        (ConfigError if it cannot) or ``python``. Both loops give the same result; the one used
        is in ``meta["loop"]``.
    """
    if loop not in LOOPS:
        raise ConfigError(f"loop: expected one of {LOOPS}, got {loop!r}")
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    cfg = config if config is not None else _default_config()
    sc = sc.within(top_speed(cfg.vehicle))
    cfg = scenario_config(cfg, sc)
    seed = cfg.simulation.seed if seed is None else seed
    plant = build_plant(cfg, sc)
    driver = sc.make_driver()
    limits = TorqueLimits(drive=cfg.vehicle.motor.torque_max,
                          regen=cfg.vehicle.motor.regen_torque_max)
    driver.reset(limits)
    ts = cfg.simulation.ts
    n = int(round((duration if duration is not None else sc.duration) / ts))
    t = np.arange(n + 1) * ts

    setup = None
    if controller_obj is None and loop != "python":
        setup, why = _compiled_setup(cfg, controller, driver, limits, t, n, loop == "compiled")
        if setup is None and loop == "compiled":
            raise ConfigError(f"loop 'compiled': not available here ({why})")
    if setup is not None:
        drv, ctl = setup
        names = tuple(plant.channels) + ECU_CHANNELS + tuple(f"ctrl_{d}" for d in ctl.diag_names)
        rec = np.full((n + 1, len(names)), np.nan)
        plant.reset(vx0=sc.vx0, seed=seed)
        bad = run_loop(plant, drv, ctl, rec, n, ts, progress)
        if bad is not None:
            raise plant.diverged(bad[1])
        used = "compiled, C controller" if ctl.c_ctrl is not None else "compiled"
    else:
        if controller_obj is None:
            ctrl = build_controller(cfg, controller)
        else:
            ctrl = controller_obj
            controller = getattr(ctrl, "name", controller)
        names, rec = _python_loop(plant, ctrl, driver, sc.vx0, seed, n, progress)
        used = "python"
    if progress is not None:
        progress(1.0)

    meta = {
        "scenario": sc.name,
        "controller": controller,
        "seed": seed,
        "ts": ts,
        "dt": cfg.simulation.dt,
        "config_hash": config_hash(cfg),
        "wheelslip_version": __version__,
        "loop": used,
    }
    return SimResult(t=t, channels={nm: rec[:, i].copy() for i, nm in enumerate(names)}, meta=meta)


def _python_loop(
    plant: Plant, ctrl, driver, vx0: float, seed: int, n: int,
    progress: Callable[[float], None] | None,
) -> tuple[tuple[str, ...], np.ndarray]:
    """The reference loop in Python: returns the channel names and the recorded (n+1, m) array."""
    diag_names = _numeric(ctrl.diagnostics)
    names = tuple(plant.channels) + ECU_CHANNELS + tuple(f"ctrl_{d}" for d in diag_names)
    rec = np.full((n + 1, len(names)), np.nan)
    n_plant = len(plant.channels)
    n_ecu = len(ECU_CHANNELS)

    has_vx = "vx_est" in diag_names
    i_vx = n_plant + ECU_CHANNELS.index("vx_est")
    meas = plant.reset(vx0=vx0, seed=seed)
    ctrl.reset()
    u = PlantInput()
    every = max(1, n // 100)
    for k in range(n + 1):
        d = driver.step(meas)
        meas.torque_request = d.torque_request
        meas.brake_pedal = d.brake_pedal
        meas.steering = d.steering
        cmd = ctrl.step(meas)
        row = rec[k]
        row[:n_plant] = plant.outputs
        w = meas.wheel_speed
        row[n_plant : n_plant + n_ecu] = (
            w[0], w[1], w[2], w[3], meas.ax, meas.ay, meas.yaw_rate, meas.vx_est,
            d.torque_request, d.brake_pedal, d.steering,
            cmd.motor_torque, float(cmd.active), cmd.kappa_ref,
        )
        if diag_names:
            diag = ctrl.diagnostics
            row[n_plant + n_ecu :] = [diag[name] for name in diag_names]
            if has_vx:  # the controller's own speed estimate is the ECU's vx_est
                row[i_vx] = diag["vx_est"]
        if k == n:
            break
        u.motor_torque = cmd.motor_torque
        u.brake_pedal = d.brake_pedal
        u.steering = d.steering
        meas = plant.step(u)
        if progress is not None and k % every == 0:
            progress(k / n)
    return names, rec


def _compiled_setup(cfg: Config, controller: str, driver, limits: TorqueLimits, t: np.ndarray,
                    n: int, build: bool):
    """(driver tables, controller setup) of the compiled loop and None, or None and why not.

    The compiled loop runs a driver it knows (:func:`wheelslip.sim.compiled.driver_setup`) with
    controller ``none``, or with a controller whose C library is cached (in the process or on
    disk) or gets built: with ``build``, or once the configuration has run
    :data:`BUILD_PERIODS` periods in this process, this run included. Without a C compiler the
    Python loop runs.
    """
    from . import c_controller
    from .compiled import ControllerSetup, driver_setup

    if controller not in CONTROLLER_NAMES:
        return None, f"unknown controller {controller!r}"  # the Python loop raises the error
    drv = driver_setup(driver, limits, t)
    if drv is None:
        return None, f"driver {type(driver).__name__} runs in Python only"
    ccfg = controller_config_for(cfg)
    if controller == "none":
        diag = make_controller("none", ccfg)
        ctl = ControllerSetup(_numeric(diag.diagnostics), passthrough=diag)
    else:
        key = (controller, config_hash(ccfg))
        _periods_run[key] = _periods_run.get(key, 0) + n
        now = build or _periods_run[key] >= BUILD_PERIODS
        try:
            c_ctrl = c_controller.cached_controller(controller, ccfg, build_missing=now)
        except CodegenError as err:  # a configuration the C export refuses, a failed build
            return None, f"C controller: {err}"
        except OSError as err:  # e.g. a cache directory that cannot be written
            return None, f"C controller cache: {err}"
        if c_ctrl is None:
            if c_controller.find_compiler() is None:
                _note_no_compiler()
                return None, "no C compiler (cc, gcc or clang on PATH, or $CC)"
            return None, "C controller not built yet for this configuration"
        try:
            ctl = ControllerSetup(_numeric(c_ctrl.diagnostics), c_ctrl=c_ctrl)
        except KeyError as err:  # a C library whose outputs lack a diagnostic
            return None, str(err)
    return (drv, ctl), None


_noted: list[bool] = []


def _note_no_compiler() -> None:
    """Warn once per process that the Python loop runs for want of a C compiler."""
    if not _noted:
        _noted.append(True)
        warnings.warn("no C compiler (cc, gcc or clang on PATH, or $CC): simulations run the "
                      "Python loop, several times slower; install one for the compiled loop",
                      RuntimeWarning, stacklevel=3)


def _numeric(diag: dict) -> tuple[str, ...]:
    """Names of the numeric diagnostics (bool is an int); text such as the mode is not recorded."""
    return tuple(k for k, v in diag.items() if isinstance(v, int | float))
