"""The ``wheelslip export-c`` command and the ``c_step_ns`` benchmark figure."""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..config import config_hash
from ..errors import CodegenError
from ..signals import Measurement
from .builder import build, build_smoke, run_smoke
from .generate import generate
from .loader import load

if TYPE_CHECKING:
    from ..setup.config import Config


def export_c(
    config: Config | str | Path | None,
    out_dir: str | Path,
    *,
    controller: str = "mpc-esc",
    check: bool = False,
    config_file: str | Path | None = None,
    gain_sets: Sequence[tuple[Config, str]] = (),
) -> Path:
    """Generate the C library of ``controller`` for a configuration (a loaded Config, or a TOML
    path; None: the package defaults).

    The controller configuration is the one the simulator runs: the ``[controller]`` section with
    the prediction model and torque limits taken from the car
    (:func:`wheelslip.setup.controller_config_for`). ``check`` also compiles and runs the
    double and float smoke tests. ``config_file`` names the TOML file in the manifest when
    ``config`` is already loaded. ``gain_sets``: further ``(configuration, label)`` whose MPC
    gains are compiled in as run-time selectable sets 1, 2, ... Returns the output directory.
    """
    from ..setup import controller_config_for
    from ..setup.config import Config, load_config

    if not isinstance(config, Config):
        config_file = config if config_file is None else config_file
        config = load_config(config)
    source = {
        "config_file": None if config_file is None else str(Path(config_file).resolve()),
        "full_config_hash": config_hash(config),
    }
    if config.vehicle.drivetrain.layout != "rear-axle-lsd":
        if gain_sets:
            raise CodegenError("--gain-set: a car with more than one motor exports its "
                               "configured controllers only")
        return export_car(config, out_dir, controller=controller, check=check, source=source,
                          name=Path(config_file).stem if config_file else "car")
    extra = [(controller_config_for(c), label) for c, label in gain_sets]
    out = generate(controller_config_for(config), out_dir, controller=controller, source=source,
                   gain_sets=extra)
    if check:
        for real in ("double", "float"):
            run_smoke(build_smoke(out, real=real))
    return out


def export_car(config: Config, out_dir: str | Path, *, controller: str, check: bool,
               source: dict, name: str) -> Path:
    """:func:`export_c` of a car with more than one motor: each motor's controller, the
    shared speed estimator and the coordinator (:func:`wheelslip.codegen.multi.write_car`);
    ``check`` also compiles and runs its smoke tests (double, float)."""
    from ..setup.motors import coordination
    from ..setup.resolve import motor_setups, tire_for
    from .multi import MultiLayout, build_car_smoke, write_car

    motors = motor_setups(config, tire_for(config), controller)
    co = coordination(motors)
    params = [m.params for m in motors if m.params is not None]
    out = write_car(out_dir, MultiLayout(co.channels, co.pairs), params, co.speed, co.shares,
                    co.yaw, car=name, radius=config.vehicle.sensors.wheel_radius, source=source)
    if check:
        for real in ("double", "float"):
            run_smoke(build_car_smoke(out, real=real))
    return out


def c_step_ns(controller: str = "mpc-esc", *, real: str = "double", n: int = 1_000_000) -> float:
    """Mean nanoseconds of one step of the compiled controller (default car and configuration),
    active (slip control and ESC running), measured by one C loop of ``n`` steps."""
    from ..setup import controller_config_for
    from ..setup.config import load_config

    cfg = controller_config_for(load_config())
    r = cfg.model.wheel_radius
    meas = Measurement(
        wheel_speed=np.array([30.0 / r, 30.0 / r, 32.0 / r, 32.2 / r]), vx_est=30.0,
        torque_request=0.8 * cfg.limits.torque_max,
    )
    with tempfile.TemporaryDirectory(prefix="wheelslip-bench-") as tmp:
        generate(cfg, tmp, controller=controller)
        ctrl = load(build(tmp, real=real))
        return ctrl.bench_ns(meas, n)


def c_step_ns_figure() -> float | None:
    """:func:`c_step_ns` rounded to 0.1 ns for ``wheelslip bench``; None without a C compiler."""
    from .builder import find_compiler

    return None if find_compiler() is None else round(c_step_ns(), 1)
