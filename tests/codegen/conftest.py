"""Fixtures of the C-export tests: one generated and compiled library per (controller,
configuration, real type) and session; tests that need a compiler skip without one."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from wheelslip.codegen import CController, build, generate, load
from wheelslip.config import config_hash
from wheelslip.control.config import ControllerConfig
from wheelslip.replay.inputs import measurements_from
from wheelslip.scenarios import get_scenario
from wheelslip.setup import controller_config_for
from wheelslip.setup.config import load_config, scenario_config
from wheelslip.signals import Measurement


def scenario_controller_config(scenario: str) -> ControllerConfig:
    """The controller configuration the runner builds for ``scenario`` (default car)."""
    return controller_config_for(scenario_config(load_config(), get_scenario(scenario)))


@pytest.fixture(scope="session")
def c_library(compiler, tmp_path_factory) -> Callable[..., Path]:
    """``c_library(name, cfg, real) -> path of the compiled library`` (built once per session)."""
    cache: dict[tuple[str, str], Path] = {}
    built: dict[tuple[str, str, str], Path] = {}

    def get(name: str, cfg: ControllerConfig, real: str = "double") -> Path:
        key = (name, config_hash(cfg))
        if key not in cache:
            cache[key] = generate(cfg, tmp_path_factory.mktemp(f"c-{name}"), controller=name)
        if key + (real,) not in built:
            built[key + (real,)] = build(cache[key], real=real, cc=compiler)
        return built[key + (real,)]

    return get


@pytest.fixture
def c_controller(c_library) -> Callable[..., CController]:
    """``c_controller(name, cfg, real)``: a fresh CController (own state) of the shared library."""

    def make(name: str, cfg: ControllerConfig, real: str = "double") -> CController:
        return load(c_library(name, cfg, real))

    return make


def measurements_of(res) -> list[Measurement]:
    """The ECU inputs recorded in a SimResult, one Measurement per controller sample."""
    return measurements_from(res.t, res.channels, load_config().vehicle.sensors.wheel_radius)


def sync_state(c: CController, py) -> None:
    """Copy the Python stack's memory into the C state (same field names, block prefix)."""
    s = py.state
    cs = c.state
    for block in ("sup", "mpc", "pid", "esc", "smc", "stab", "speed", "diag"):
        obj = getattr(s, block)
        for f in obj.__slots__:
            name = f"{block}_{f}"
            if not hasattr(type(cs), name):  # ctypes would silently add a Python attribute
                raise AttributeError(f"C state has no field {name}")
            value = getattr(obj, f)
            if isinstance(value, list):  # a fixed-length C array
                getattr(cs, name)[:] = value
            else:
                setattr(cs, name, value)
    cs.vx = s.vx
    cs.kappa_est = s.kappa_est
    cs.kappa_ref = s.kappa_ref
