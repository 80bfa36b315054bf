"""Scenario definition and registry keyed by name."""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ..errors import ScenarioError
from .driver import Driver


@dataclass(frozen=True)
class Scenario:
    """A manoeuvre: initial speed, duration, a driver, the road, and controller settings it needs.

    ``road`` holds the fields of :class:`wheelslip.vehicle.road.RoadConfig` (friction levels and
    steps); ``controller`` holds overrides of the controller configuration (e.g. the ESC's initial
    estimate) that belong to the manoeuvre rather than the car.
    """

    name: str
    description: str
    duration: float  #: s
    vx0: float  #: initial speed (m/s)
    make_driver: Callable[[], Driver]
    road: dict[str, Any] = field(default_factory=dict)
    controller: dict[str, Any] = field(default_factory=dict)
    paper: str = ""  #: which figure/section of the paper it reproduces, if any


_REGISTRY: dict[str, Scenario] = {}


def register(scenario: Scenario) -> Scenario:
    """Add a scenario to the registry (names are unique)."""
    if scenario.name in _REGISTRY:
        raise ScenarioError(f"scenario {scenario.name!r} is already registered")
    _REGISTRY[scenario.name] = scenario
    return scenario


def _all() -> dict[str, Scenario]:
    """Built-in and user manoeuvres (``WHEELSLIP_SCENARIOS``) by name; a user file may not reuse
    a built-in name."""
    from . import library  # noqa: F401  (registers the built-in scenarios)
    from .user import user_scenarios

    users = user_scenarios()
    for name, s in users.items():
        if name in _REGISTRY:
            raise ScenarioError(f"{s.paper.removeprefix('file ')}: scenario name {name!r} is a "
                                "built-in manoeuvre; choose another name")
    return {**_REGISTRY, **users}


def get_scenario(name: str) -> Scenario:
    """Look a scenario up by name, or load a ``.toml`` file (see :mod:`.user`); unknown names
    raise ScenarioError listing close matches."""
    if name.endswith(".toml"):
        from .user import load_scenario_file

        return load_scenario_file(name)
    known = _all()
    try:
        return known[name]
    except KeyError:
        close = difflib.get_close_matches(name, known, n=3)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise ScenarioError(
            f"unknown scenario {name!r}{hint} (expected one of: {', '.join(sorted(known))}, "
            "or a manoeuvre file NAME.toml)"
        ) from None


def list_scenarios() -> list[Scenario]:
    """All built-in and user scenarios, sorted by name."""
    known = _all()
    return [known[k] for k in sorted(known)]
