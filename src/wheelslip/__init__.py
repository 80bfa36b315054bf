"""wheelslip: wheel-slip control for electric race cars.

Simulator (Magic Formula 5.2/6.x tires, rear-wheel-drive electric car), analytic MPC with integral
action, extremum-seeking optimal-slip estimation, preference-based tuning and C export.

The curated API is loaded on first use (``import wheelslip`` stays light):

>>> import wheelslip as ws
>>> res = ws.simulate("paper-braking-mu-drop", controller="mpc-esc", duration=0.2)
>>> print(f"{res.t[-1]:.3f} s")
0.200 s
>>> ws.compute_metrics(res)["lost_control"]
False

========================  ==========================================================
``simulate``              one closed-loop run -> ``SimResult`` (:mod:`wheelslip.sim.runner`)
``compute_metrics``       the metrics of a run (:mod:`wheelslip.sim.metrics`)
``save_run``              ``result.csv``, ``metrics.json`` and plots of a run
``load_config``           TOML configuration -> ``Config`` (:mod:`wheelslip.setup.config`)
``get_scenario``          a manoeuvre by name or ``.toml`` file
``make_controller``       a controller by name or ``fmu:PATH``, for a car (:mod:`wheelslip.fmi`)
``check_controller``      the checker every controller passes
``load_tire``             a ``.tir`` file -> tire (:func:`wheelslip.tire.load`)
``Plant``                 the car: ``reset()``, ``step()`` (:mod:`wheelslip.vehicle.plant`)
``CGLISp``                the preference-based optimiser (:mod:`wheelslip.tune.cglisp`)
``generate_c``            C99 sources of a controller (:func:`wheelslip.codegen.generate`)
``build_c``               compile them (:func:`wheelslip.codegen.build`)
``load_c``                load the library as a Python controller (:func:`wheelslip.codegen.load`)
========================  ==========================================================
"""

from __future__ import annotations

import importlib
from typing import Any

#: Public name -> (module, attribute), imported on first access.
_API: dict[str, tuple[str, str]] = {
    # (the installed metadata's version: reading it imports importlib.metadata, 30-60 ms)
    "__version__": ("wheelslip.version", "__version__"),
    "simulate": ("wheelslip.sim.runner", "simulate"),
    "compute_metrics": ("wheelslip.sim.metrics", "compute_metrics"),
    "save_run": ("wheelslip.save", "save_run"),
    "load_config": ("wheelslip.setup.config", "load_config"),
    "get_scenario": ("wheelslip.scenarios", "get_scenario"),
    "make_controller": ("wheelslip.fmi.factory", "make_controller"),
    "check_controller": ("wheelslip.control", "check_controller"),
    "load_tire": ("wheelslip.tire", "load"),
    "Plant": ("wheelslip.vehicle.plant", "Plant"),
    "CGLISp": ("wheelslip.tune.cglisp", "CGLISp"),
    "generate_c": ("wheelslip.codegen", "generate"),
    "build_c": ("wheelslip.codegen", "build"),
    "load_c": ("wheelslip.codegen", "load"),
}

__all__ = [*_API]


def __getattr__(name: str) -> Any:
    """Import the API member ``name`` on first use (PEP 562) and keep it."""
    try:
        module, attr = _API[name]
    except KeyError:
        raise AttributeError(f"module 'wheelslip' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_API})
