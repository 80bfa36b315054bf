"""The scenario record and the table of built-in manoeuvres it is registered in."""

from __future__ import annotations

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
