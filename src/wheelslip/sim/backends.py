"""The simulation backends: the Python loop and the compiled loop, two objects behind one small
interface, chosen by name (:func:`wheelslip.sim.runner.simulate`'s ``backend``).

* :class:`PythonBackend` (``"python"``): the readable reference loop, one Python call of the
  driver, the controller and the plant per period. It runs everything: user-written controller
  objects, FMU controllers, drivers of any type.
* :class:`CompiledBackend` (``"compiled"``): the whole loop in one numba function
  (:mod:`.compiled`) calling the exported C controller (:mod:`.c_controller`, one library per
  controller structure, the configuration's parameters set per run). It runs the built-in
  controllers (and ``none``) with the drivers it knows, given a C compiler.

Both give the same numbers, channel by channel and bit for bit (the tests hold them equal).
``backend=None`` takes the compiled loop where it can run and the Python loop otherwise; the
loop used is in ``SimResult.meta["loop"]``. Saving and plotting sit above :mod:`wheelslip.sim`
(:mod:`wheelslip.save`, :mod:`wheelslip.plots`).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..codegen.layout import ECU_CHANNELS
from ..codegen.multi import MultiController, MultiLayout
from ..control.base import Controller
from ..control.stack import PASS_THROUGH_DIAGNOSTICS, controller_from
from ..control.supervisor import SupervisorParams
from ..errors import CodegenError, ConfigError
from ..faults import Injector
from ..fmi.factory import make_controller as make_run_controller
from ..setup import RunSetup
from ..setup.motors import coordination, multi_motor_controller
from ..signals import PlantInput
from ..vehicle.layout import O_VX
from ..vehicle.plant import Plant
from ..vehicle.sensors import GroundSpeedSensor

#: The recorded channel of the ground-speed sensor, on a car that has one (m/s).
GROUND_CHANNEL = "meas_ground_speed"

#: The backends' names (``simulate(backend=...)``, ``--backend``).
BACKEND_NAMES = ("compiled", "python")


@dataclass
class LoopRun:
    """One run as a backend takes it: the resolved set-up (its plant, torque limits and compiled
    controller parameters), its plant (not yet reset), the reset driver, the period times ``t``
    (``n + 1`` of them), the sensor seed, the controller: a name (``none``, a built-in,
    ``fmu:...``) or ``controller_obj``, and the faults' injector."""

    setup: RunSetup
    plant: Plant
    driver: Any
    t: np.ndarray
    n: int
    seed: int
    controller: str
    controller_obj: Controller | None = None
    progress: Callable[[float], None] | None = None
    injector: Injector | None = None  #: the run's faults in the loop (None: none)


@dataclass
class LoopOutput:
    """What a backend recorded: channel names, the ``(n + 1, m)`` array, the loop used (for
    ``meta["loop"]``), the controller's recorded name and the built-in stack it holds, if any."""

    names: tuple[str, ...]
    rec: np.ndarray
    loop: str
    controller: str
    stack: str | None = None


class Unavailable(Exception):
    """The backend cannot run this run after all (e.g. its C library failed to build); raised
    before the plant is touched, so another backend can run it."""


class Backend(Protocol):
    """A loop that runs :class:`LoopRun`\\ s."""

    name: str

    def unsupported(self, run: LoopRun) -> str | None:
        """Why this backend cannot run ``run`` (None: it can try)."""

    def run(self, run: LoopRun) -> LoopOutput:
        """Run ``run``; :class:`Unavailable` if it cannot after all."""


class PythonBackend:
    """The reference loop in Python: any controller object, any driver."""

    name = "python"

    def unsupported(self, run: LoopRun) -> str | None:
        return None

    def run(self, run: LoopRun) -> LoopOutput:
        controller = run.controller
        if run.controller_obj is not None:
            ctrl = run.controller_obj
            controller = getattr(ctrl, "name", controller)
        elif run.setup.motors:
            ctrl = multi_motor_controller(run.setup.motors)
        elif run.setup.params is not None:
            ctrl = controller_from(run.setup.params)
        else:
            ctrl = make_run_controller(controller, run.setup.controller)  # fmu:...
        names, rec = python_loop(run.plant, ctrl, run.driver, run.setup.scenario.vx0, run.seed,
                                 run.n, run.progress, run.injector)
        # e.g. the built-in controller an FMU holds
        return LoopOutput(names, rec, "python", controller, getattr(ctrl, "stack", None))


class CompiledBackend:
    """The compiled loop (:mod:`.compiled`): a built-in controller's C library or ``none``."""

    name = "compiled"

    def unsupported(self, run: LoopRun) -> str | None:
        from . import c_controller

        if run.controller_obj is not None:
            return "a controller object runs in Python"
        motors = run.setup.motors
        if motors and any(m.params is None or m.params.name == "none" for m in motors):
            return f"controller {run.controller!r} on a car with more than one motor runs in " \
                "the Python loop"
        cp = motors[0].params if motors else run.setup.params
        if cp is None:  # no built-in: an FMU, or a name that is none
            return f"controller {run.controller!r} runs in Python only"
        from .compiled import knows_driver

        if not knows_driver(run.driver):
            return f"driver {type(run.driver).__name__} runs in Python only"
        inj = run.injector
        if inj is not None and (inj.sensor or inj.actuator):
            return "sensor and actuator faults run in the Python loop"
        if cp.name != "none" and c_controller.find_compiler() is None:
            return NO_COMPILER
        return None

    def run(self, run: LoopRun) -> LoopOutput:
        from .compiled import FAULT_HOLD, FAULT_NAN, driver_setup, run_loop

        drv = driver_setup(run.driver, run.setup.limits, run.t)
        if drv is None:  # pragma: no cover - unsupported() checked the type
            raise Unavailable(f"driver {type(run.driver).__name__} runs in Python only")
        dropout = run.injector.dropout if run.injector is not None else None
        if dropout is not None:
            drv.fault = FAULT_NAN if dropout.faults.wheel_dropout_mode == "nan" else FAULT_HOLD
            drv.lost = dropout.lost_table(run.t.shape[0])
            drv.radius = float(dropout.radius)
        ctl = _controller_setup(run)
        plant = run.plant
        names = tuple(plant.channels) + ECU_CHANNELS + tuple(f"ctrl_{d}" for d in ctl.diag_names) \
            + ((GROUND_CHANNEL,) if plant.sensors.params.ground_speed else ())
        rec = np.full((run.n + 1, len(names)), np.nan)
        plant.reset(vx0=run.setup.scenario.vx0, seed=run.seed)
        bad = run_loop(plant, drv, ctl, rec, run.n, run.seed, run.progress)
        if bad is not None:
            raise plant.diverged(bad[1])
        used = "compiled, C controller" if ctl.c_ctrl is not None else "compiled"
        return LoopOutput(names, rec, used, run.controller)


NO_COMPILER = "no C compiler (cc, gcc or clang on PATH, or $CC)"


def _controller_setup(run: LoopRun):
    """The compiled loop's controller: pass-through for ``none``, else the C library of the
    controller's structure with the run's compiled parameters (built if missing)."""
    from . import c_controller
    from .compiled import ControllerSetup

    if run.setup.motors:
        return _multi_setup(run)
    cp = run.setup.params
    if cp is None:  # pragma: no cover - unsupported() checked the name
        raise Unavailable(f"controller {run.controller!r} runs in Python only")
    if cp.name == "none":
        sup = cp.params
        assert isinstance(sup, SupervisorParams)  # the pass-through's parameters
        return ControllerSetup(numeric(PASS_THROUGH_DIAGNOSTICS),
                               limits=(sup.torque_min, sup.torque_max),
                               constants=PASS_THROUGH_DIAGNOSTICS)
    try:
        c_ctrl = c_controller.cached_controller(cp)
    except CodegenError as err:  # a configuration the C export refuses, a failed build
        raise Unavailable(f"C controller: {err}") from None
    except OSError as err:  # e.g. a cache directory that cannot be written
        raise Unavailable(f"C controller cache: {err}") from None
    if c_ctrl is None:
        raise Unavailable(NO_COMPILER)
    try:
        return ControllerSetup(numeric(c_ctrl.diagnostics), c_ctrl=c_ctrl)
    except KeyError as err:  # a C library whose outputs lack a diagnostic
        raise Unavailable(str(err)) from None


def _multi_setup(run: LoopRun):
    """The compiled loop's controller of a car with more than one motor: the C coordinator of
    its layout over each motor's C library with its parameters and the shared speed
    estimator's (every library built if missing)."""
    from . import c_controller
    from .compiled import ControllerSetup

    co = coordination(run.setup.motors)
    layout = MultiLayout(co.channels, co.pairs)
    try:
        libs = [c_controller.cached_controller(m.params) for m in run.setup.motors
                if m.params is not None]
        speed = c_controller.cached_controller(co.speed)
        if speed is None or any(c is None for c in libs):
            raise Unavailable(NO_COMPILER)
        lib = c_controller.cached_multi(layout, speed)
        if lib is None:  # pragma: no cover - the controllers' libraries needed a compiler
            raise Unavailable(NO_COMPILER)
        mc = MultiController(lib, layout, libs, speed, co.shares, co.yaw,
                             numeric(speed.diagnostics))
    except CodegenError as err:  # a configuration the C export refuses, a failed build
        raise Unavailable(f"C controller: {err}") from None
    except OSError as err:  # e.g. a cache directory that cannot be written
        raise Unavailable(f"C controller cache: {err}") from None
    try:
        return ControllerSetup(multi=mc)
    except KeyError as err:  # a C library whose outputs lack a diagnostic
        raise Unavailable(str(err)) from None


BACKENDS: dict[str, Backend] = {"compiled": CompiledBackend(), "python": PythonBackend()}


def run_on(backend: str | None, run: LoopRun) -> LoopOutput:
    """Run ``run`` on the backend named ``backend`` (ConfigError if it cannot), or with None on
    the compiled loop where it can run and on the Python loop otherwise (warning once per
    process when only a missing C compiler keeps a built-in controller in Python)."""
    if backend is not None:
        if backend not in BACKENDS:
            raise ConfigError(f"backend: expected one of {BACKEND_NAMES}, got {backend!r}")
        b = BACKENDS[backend]
        why = b.unsupported(run)
        if why is None:
            try:
                return b.run(run)
            except Unavailable as err:
                why = str(err)
        raise ConfigError(f"backend {backend!r}: not available here ({why})")
    compiled = BACKENDS["compiled"]
    why = compiled.unsupported(run)
    if why is None:
        try:
            return compiled.run(run)
        except Unavailable as err:
            why = str(err)
    if why == NO_COMPILER:
        _note_no_compiler()
    return BACKENDS["python"].run(run)


_noted: list[bool] = []


def _note_no_compiler() -> None:
    """Warn once per process that the Python loop runs for want of a C compiler."""
    if not _noted:
        _noted.append(True)
        warnings.warn("no C compiler (cc, gcc or clang on PATH, or $CC): simulations run the "
                      "Python loop, several times slower; install one for the compiled loop",
                      RuntimeWarning, stacklevel=4)


def python_loop(
    plant: Plant, ctrl, driver, vx0: float, seed: int, n: int,
    progress: Callable[[float], None] | None, inj: Injector | None = None,
) -> tuple[tuple[str, ...], np.ndarray]:
    """The reference loop in Python: returns the channel names and the recorded (n+1, m) array.
    ``inj``: the faults (sensor faults on what the controller reads and what is recorded,
    actuator faults on the torque reaching the plant)."""
    diag_names = numeric(ctrl.diagnostics)
    # a ground-speed sensor: its reading into each measurement, recorded after the diagnostics
    ground = GroundSpeedSensor(plant.sensors.params) if plant.sensors.params.ground_speed \
        else None
    names = tuple(plant.channels) + ECU_CHANNELS + tuple(f"ctrl_{d}" for d in diag_names) + (
        (GROUND_CHANNEL,) if ground is not None else ())
    rec = np.full((n + 1, len(names)), np.nan)
    n_plant = len(plant.channels)
    n_ecu = len(ECU_CHANNELS)
    n_diag = len(diag_names)

    has_vx = "vx_est" in diag_names
    i_vx = n_plant + ECU_CHANNELS.index("vx_est")
    meas = plant.reset(vx0=vx0, seed=seed)
    if ground is not None:
        meas.ground_speed = ground.reset(float(plant.outputs[O_VX]), seed)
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
            row[n_plant + n_ecu : n_plant + n_ecu + n_diag] = [diag[name] for name in diag_names]
            if has_vx:  # the controller's own speed estimate is the ECU's vx_est
                row[i_vx] = diag["vx_est"]
        if ground is not None:
            row[-1] = meas.ground_speed
        if k == n:
            break
        u.motor_torque = cmd.motor_torque if inj is None else inj.torque(meas.t, cmd.motor_torque)
        u.motor_torques = cmd.motor_torques
        u.brake_pedal = d.brake_pedal
        u.steering = d.steering
        meas = plant.step(u)
        if ground is not None:
            meas.ground_speed = ground.sample(float(plant.outputs[O_VX]))
        if progress is not None and k % every == 0:
            progress(k / n)
    return names, rec


def numeric(diag: dict) -> tuple[str, ...]:
    """Names of the numeric diagnostics (bool is an int); text such as the mode is not recorded."""
    return tuple(k for k, v in diag.items() if isinstance(v, int | float))
