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

import numpy as np

from ..config import config_hash
from ..control.base import Controller
from ..control.config import ControllerConfig
from ..control.stack import CONTROLLER_NAMES, make_controller
from ..errors import CodegenError, ConfigError
from ..faults import FaultsConfig, injector_for
from ..fmi.factory import make_controller as make_run_controller
from ..rules import check_duration
from ..scenarios import Scenario, TorqueLimits
from ..setup import Config, RunSetup, resolve
from ..setup.derive import static_rear_wheel_load
from ..signals import PlantInput
from ..vehicle.plant import Plant
from ..version import __version__
from .compiled import ECU_CHANNELS, run_loop
from .result import SimResult


def build_plant(setup: RunSetup) -> Plant:
    """The plant of a resolved run: the configured car and tire on the run's road."""
    cfg = setup.config
    _warn_ecu_radius(cfg, setup.tire)
    return Plant(cfg.vehicle, setup.tire, setup.road, ts=cfg.simulation.ts, dt=cfg.simulation.dt)


#: ECU wheel radius off the tire's rolling radius by more than this share gets a warning (-).
RADIUS_TOLERANCE = 0.02


def _warn_ecu_radius(cfg: Config, tire) -> None:
    """Warn when ``[vehicle.sensors] wheel_radius`` (the ECU's one radius) is far from the rear
    tire's effective rolling radius at its static load and 30 m/s: every speed the ECU computes
    is then off by that share (a new tire file needs a new radius)."""
    fz = static_rear_wheel_load(cfg.vehicle)
    r_ecu = cfg.vehicle.sensors.wheel_radius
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
    controller: str | Controller = "none",
    config: Config | None = None,
    seed: int | None = None,
    duration: float | None = None,
    progress: Callable[[float], None] | None = None,
    controller_obj: Controller | None = None,
    loop: str = "auto",
    faults: FaultsConfig | None = None,
) -> SimResult:
    """Run one scenario in closed loop and return the recorded :class:`SimResult`.

    Parameters
    ----------
    scenario : name in the registry or a Scenario.
    controller : ``mpc-esc``, ``mpc``, ``pid-smc``, ``pid`` or ``none`` (driver's request),
        or ``fmu:PATH.fmu[?map=MAP.toml]`` (an FMU controller, docs/fmi.md), made for the car as
        :func:`wheelslip.make_controller` makes it, or a controller object (as
        ``controller_obj``).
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
    faults : the run's faults (:mod:`wheelslip.faults`); default ``config.faults``. A run with
        sensor or actuator faults runs the Python loop.
    """
    if loop not in LOOPS:
        raise ConfigError(f"loop: expected one of {LOOPS}, got {loop!r}")
    if not isinstance(controller, str):
        controller_obj, controller = controller, "none"
    if duration is not None:
        duration = check_duration(duration)
    setup = resolve(config, scenario)
    sc, cfg = setup.scenario, setup.config
    seed = cfg.simulation.seed if seed is None else seed
    plant = build_plant(setup)
    driver = sc.make_driver()
    limits = TorqueLimits(drive=cfg.vehicle.motor.torque_max,
                          regen=cfg.vehicle.motor.regen_torque_max)
    driver.reset(limits)
    ts = cfg.simulation.ts
    n = int(round((duration if duration is not None else sc.duration) / ts))
    t = np.arange(n + 1) * ts

    faults = cfg.faults if faults is None else faults
    inj = injector_for(faults, cfg, seed, controller_obj)
    compiled = None
    if controller_obj is None and loop != "python":
        compiled, why = (None, "faults run in the Python loop") if inj else _compiled_setup(
            setup.controller, controller, driver, limits, t, n, loop == "compiled")
        if compiled is None and loop == "compiled":
            raise ConfigError(f"loop 'compiled': not available here ({why})")
    if compiled is not None:
        drv, ctl = compiled
        names = tuple(plant.channels) + ECU_CHANNELS + tuple(f"ctrl_{d}" for d in ctl.diag_names)
        rec = np.full((n + 1, len(names)), np.nan)
        plant.reset(vx0=sc.vx0, seed=seed)
        bad = run_loop(plant, drv, ctl, rec, n, ts, progress)
        if bad is not None:
            raise plant.diverged(bad[1])
        used = "compiled, C controller" if ctl.c_ctrl is not None else "compiled"
        stack = None
    else:
        ctrl: Controller
        if controller_obj is None:
            ctrl = make_run_controller(controller, setup.controller)
        else:
            ctrl = controller_obj
            controller = getattr(ctrl, "name", controller)
        names, rec = _python_loop(plant, ctrl, driver, sc.vx0, seed, n, progress, inj)
        used = "python"
        stack = getattr(ctrl, "stack", None)  # e.g. the built-in controller an FMU holds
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
    if stack:
        meta["stack"] = stack
    if faults.active:
        meta["faults"] = faults.model_dump(mode="json")
    return SimResult(t=t, channels={nm: rec[:, i].copy() for i, nm in enumerate(names)}, meta=meta)


def _python_loop(
    plant: Plant, ctrl, driver, vx0: float, seed: int, n: int,
    progress: Callable[[float], None] | None, inj=None,
) -> tuple[tuple[str, ...], np.ndarray]:
    """The reference loop in Python: returns the channel names and the recorded (n+1, m) array.
    ``inj``: a :class:`wheelslip.faults.Injector` (sensor faults on what the controller reads and
    records, actuator faults on the torque reaching the plant)."""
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
        if inj is not None:
            inj.sensors(meas)
        cmd = ctrl.step(meas)
        row = rec[k]
        row[:n_plant] = plant.outputs
        w = meas.wheel_speed
        row[n_plant : n_plant + n_ecu] = (
            w[0], w[1], w[2], w[3], meas.ax, meas.ay, meas.yaw_rate, meas.vx_est,
            meas.torque_request, meas.brake_pedal, meas.steering,
            cmd.motor_torque, float(cmd.active), cmd.kappa_ref,
        )
        if diag_names:
            diag = ctrl.diagnostics
            row[n_plant + n_ecu :] = [diag[name] for name in diag_names]
            if has_vx:  # the controller's own speed estimate is the ECU's vx_est
                row[i_vx] = diag["vx_est"]
        if k == n:
            break
        u.motor_torque = cmd.motor_torque if inj is None else inj.torque(meas.t, cmd.motor_torque)
        u.brake_pedal = d.brake_pedal
        u.steering = d.steering
        meas = plant.step(u)
        if progress is not None and k % every == 0:
            progress(k / n)
    return names, rec


def _compiled_setup(ccfg: ControllerConfig, controller: str, driver, limits: TorqueLimits,
                    t: np.ndarray, n: int, build: bool):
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
