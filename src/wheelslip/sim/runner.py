"""Fixed-step closed-loop runner: driver -> controller (zero-order hold at Ts) -> plant -> recorder.

The plant integrates with its own fixed step ``dt`` inside each controller period ``Ts``; the ratio
is checked by the plant. One controller call per period, as on the ECU.

Two backends give the same numbers (:mod:`.backends`): the compiled loop (:mod:`.compiled`:
driver, exported C controller, plant, sensors and recorder in one numba function) and the Python
loop (the readable reference, and the loop of user-written controllers and drivers).
``simulate(backend=...)`` chooses by name; by default the compiled loop runs where it can.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..config import config_hash
from ..control.base import Controller
from ..errors import ConfigError
from ..faults import FaultsConfig, injector_for
from ..rules import check_duration
from ..scenarios import Scenario
from ..setup import Config, RunSetup, resolve
from ..vehicle.layout import WHEELS
from ..vehicle.plant import Plant
from ..version import __version__
from .backends import BACKEND_NAMES, LoopRun, run_on
from .result import SimResult


def build_plant(setup: RunSetup) -> Plant:
    """The plant of a resolved run: the configured car and tire on the run's road."""
    return Plant.of(setup.plant)


#: The former ``loop`` names: ``auto`` is ``backend=None``.
LOOPS = ("auto", *BACKEND_NAMES)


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
    backend: str | None = None,
    loop: str | None = None,
    faults: FaultsConfig | None = None,
) -> SimResult:
    """Run one scenario in closed loop and return the recorded :class:`SimResult`.

    Parameters
    ----------
    scenario : name in the registry or a Scenario.
    controller : ``mpc-esc``, ``mpc``, ``pid-smc``, ``pid`` or ``none`` (driver's request), a
        paper stack (``mpc-esc-paper``, ``mpc-paper``: the built-in stack on the paper's scheme,
        :mod:`wheelslip.setup.stacks`; ``meta["stack"]`` names the built-in),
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
    backend : ``compiled`` (the compiled loop with the C controller; ConfigError if it cannot
        run this controller or driver), ``python`` (the reference loop), or None: the compiled
        loop where it can run (a built-in controller or ``none``, a driver it knows, a C
        compiler), else the Python loop (:mod:`wheelslip.sim.backends`). Both give the same
        result; the loop used is in ``meta["loop"]``.
    loop : the former name of ``backend`` (``auto`` is None).
    faults : the run's faults (:mod:`wheelslip.faults`); default ``config.faults``. Sensor and
        actuator fault events run on the Python loop; wheel-speed dropouts run on either.
    """
    backend = _backend_name(backend, loop)
    if not isinstance(controller, str):
        controller_obj, controller = controller, "none"
    if duration is not None:
        duration = check_duration(duration)
    setup = resolve(config, scenario, None if controller_obj is not None else controller)
    sc, cfg, pp = setup.scenario, setup.config, setup.plant
    seed = cfg.simulation.seed if seed is None else seed
    plant = Plant.of(pp)
    driver = sc.make_driver()
    driver.reset(setup.limits)
    ts = pp.ts
    n = int(round((duration if duration is not None else sc.duration) / ts))
    t = np.arange(n + 1) * ts
    faults = cfg.faults if faults is None else faults
    inj = injector_for(faults, pp.sensors.radius, ts, setup.limits.drive, seed, controller_obj)
    out = run_on(backend, LoopRun(setup, plant, driver, t, n, seed, controller, controller_obj,
                                  progress, inj))
    if progress is not None:
        progress(1.0)

    meta = {
        "scenario": sc.name,
        "controller": out.controller,
        "seed": seed,
        "ts": ts,
        "dt": pp.dt,
        "config_hash": config_hash(cfg),
        "wheelslip_version": __version__,
        "loop": out.loop,
    }
    cp = setup.params
    # the built-in stack an FMU holds, or the one a paper stack's name runs
    stack = out.stack or (cp.name if cp is not None and cp.name != out.controller else None)
    if stack:
        meta["stack"] = stack
    if faults.active:
        meta["faults"] = faults.model_dump(mode="json")
    if setup.motors:  # each motor's wheels, for its slip figures
        meta["motors"] = {m.view.name: sorted({WHEELS[i] for i in m.view.wheels})
                          for m in setup.motors}
    # one transposing copy, the channels its rows: a strided copy per channel reads the whole
    # sample-major record once each (104 channels: 11 ms against 2.5 ms for a 100 s run)
    by_channel = np.ascontiguousarray(out.rec.T)
    return SimResult(t=t, channels={nm: by_channel[i] for i, nm in enumerate(out.names)}, meta=meta)


def _backend_name(backend: str | None, loop: str | None) -> str | None:
    """The backend asked for by ``backend`` or its alias ``loop`` (ConfigError for another name,
    or for the two naming different backends)."""
    if loop is not None:
        if loop not in LOOPS:
            raise ConfigError(f"loop: expected one of {LOOPS}, got {loop!r}")
        alias = None if loop == "auto" else loop
        if backend is not None and backend != alias:
            raise ConfigError(f"backend {backend!r} and loop {loop!r}: give one of them")
        backend = alias
    if backend is not None and backend not in BACKEND_NAMES:
        raise ConfigError(f"backend: expected one of {BACKEND_NAMES} or None, got {backend!r}")
    return backend
