"""The controller stacks a run can name: the built-in controllers, and the paper's scheme run
beside ours (``mpc-esc-paper``, ``mpc-paper``): a built-in stack on the configuration with
:data:`PAPER_SCHEME` applied. :func:`stack_for` is the one place that turns such a name into the
built-in controller and the configuration it runs on (the front door, ``simulate``,
``reproduce`` and the figures all go through it)."""

from __future__ import annotations

from typing import Any, overload

from ..config import deep_merge, validate
from ..control.config import ControllerConfig, controller_config
from ..control.stack import CONTROLLER_NAMES
from .config import Config

#: The paper's scheme exactly, run beside ours (``mpc-esc``, whose defaults add the robust ESC,
#: the stability layer and counter torque: docs/controllers.md) as ``mpc-esc-paper``.
PAPER_SCHEME: dict[str, Any] = {
    "esc": {"robust": False, "symmetric_slip": False, "frequency": 1.0, "gain": 60.0,
            "amplitude_ratio": 0.0, "direction_coupling": 1.0, "coupling_time": 0.0,
            "speed_slope_rate": 0.0, "normalised_gain": 0.0, "dither_bias": 0.0,
            "kappa_init": 0.03},
    "stability": {"enabled": False},
    "supervisor": {"counter_torque": 0.0, "activation": "paper", "handover": "paper",
                   "kappa_fixed": 0.044, "launch_slip_speed": 0.0},
    "mpc": {"actuator_model": "none", "weight_scaling": "none", "low_speed_gain": 0.0,
            "reference_preview": False},
    "limits": {"power_max": 0.0, "regen_power_max": 0.0},
    "model": {"load_radius": False},
    "estimator": {"enabled": False},
    "diagnosis": {"enabled": False},
}

#: A stack name ending so is the paper's scheme of the built-in stack named before it.
PAPER_SUFFIX = "-paper"
#: The paper's stacks (its figures' ``mpc-esc-paper`` and the tracking ``mpc-paper``).
PAPER_STACKS = ("mpc-esc-paper", "mpc-paper")
#: Every stack name a run takes: the built-in controllers, then the paper's.
STACK_NAMES = CONTROLLER_NAMES + PAPER_STACKS


def paper_controller(ccfg: ControllerConfig | dict) -> ControllerConfig:
    """The controller configuration ``ccfg`` (a partial dict is validated first) with the
    paper's scheme over the fields it set (PAPER_SCHEME)."""
    cc = ccfg if isinstance(ccfg, ControllerConfig) else controller_config(ccfg)
    return validate(ControllerConfig, deep_merge(cc.model_dump(exclude_unset=True), PAPER_SCHEME),
                    "paper scheme")


def paper_scheme(cfg: Config) -> Config:
    """``cfg`` with the paper's ESC and without the additions of ours (PAPER_SCHEME)."""
    return cfg.model_copy(update={"controller": paper_controller(cfg.controller)})


@overload
def stack_for(name: str, cfg: Config) -> tuple[str, Config]: ...
@overload
def stack_for(name: str, cfg: ControllerConfig | dict) -> tuple[str, ControllerConfig | dict]: ...


def stack_for(name: str, cfg: Config | ControllerConfig | dict
              ) -> tuple[str, Config | ControllerConfig | dict]:
    """The controller a stack ``name`` runs and the configuration it runs on: for a paper stack
    the built-in stack before the suffix, on :func:`paper_scheme` of a Config or
    :func:`paper_controller` of a controller configuration; any other name (a built-in,
    ``fmu:...``) and ``cfg`` as they are."""
    if name not in PAPER_STACKS:
        return name, cfg
    base = name.removesuffix(PAPER_SUFFIX)
    return base, paper_scheme(cfg) if isinstance(cfg, Config) else paper_controller(cfg)
