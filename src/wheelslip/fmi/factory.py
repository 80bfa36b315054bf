"""The controller factory every command and the front door use: built-in names as
:func:`wheelslip.setup.make_controller` makes them, ``fmu:PATH[?map=MAP]`` an FMU
(:class:`~wheelslip.fmi.adapter.FmuController`)."""

from __future__ import annotations

from typing import Any

from ..control.config import ControllerConfig, controller_config
from ..setup import Config, controller_config_for, default_config
from ..setup import make_controller as make_stack
from .spec import is_fmu, parse


def make_controller(name: str, config: Config | ControllerConfig | dict | None = None) -> Any:
    """Controller ``name`` for a car: ``mpc-esc``, ``mpc``, ``pid-smc``, ``pid``, ``none``, a
    paper stack (``mpc-esc-paper``, ``mpc-paper``: :mod:`wheelslip.setup.stacks`), or
    ``fmu:PATH.fmu`` (``?map=MAP.toml`` for its channel map, docs/fmi.md).

    ``config``: a :class:`Config` (the controller made for its car, as :func:`wheelslip.simulate`
    makes it), ``None`` (the package's car), or a ControllerConfig or a (partial) dict of one.
    """
    if not is_fmu(name):
        return make_stack(name, config)
    from .adapter import FmuController

    if config is None:
        config = default_config()
    if isinstance(config, Config):
        ccfg = controller_config_for(config)
    elif isinstance(config, ControllerConfig):
        ccfg = config
    else:
        ccfg = controller_config(config)
    return FmuController(parse(name), ccfg)
