"""The setup layer: a configuration and a manoeuvre resolved once into what the simulation
(:mod:`wheelslip.sim`) and the C export (:mod:`wheelslip.codegen`) take. Below both; imports
nothing above :mod:`wheelslip.scenarios`."""

from .config import Config, SimulationConfig, TireConfig, load_config, scenario_config
from .resolve import (
    RunSetup,
    controller_config_for,
    default_config,
    make_controller,
    resolve,
    tire_for,
)
from .stacks import PAPER_STACKS, STACK_NAMES, paper_scheme, stack_for

__all__ = [
    "PAPER_STACKS",
    "STACK_NAMES",
    "Config",
    "RunSetup",
    "SimulationConfig",
    "TireConfig",
    "controller_config_for",
    "default_config",
    "load_config",
    "make_controller",
    "paper_scheme",
    "resolve",
    "scenario_config",
    "stack_for",
    "tire_for",
]
