"""The scenario record and the table of built-in manoeuvres it is registered in."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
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
    #: the fastest speed the manoeuvre asks for (m/s), and how its speeds scale for a car that
    #: cannot reach it: ``scaled(s)`` is the manoeuvre with every speed times ``s`` < 1
    v_max: float = 0.0
    scaled: Callable[[Scenario, float], Scenario] | None = None

    def within(self, top_speed: float) -> Scenario:
        """The manoeuvre for a car of ``top_speed`` (m/s): unchanged when its fastest speed is
        at most :data:`TOP_SPEED_SHARE` of it, else every speed scaled down to that (a manoeuvre
        beyond the car's envelope would judge the motor's speed limit, not slip control)."""
        reach = TOP_SPEED_SHARE * top_speed
        if self.scaled is None or not self.v_max > reach:
            return self
        s = reach / self.v_max
        out = self.scaled(self, s)
        return replace(out, v_max=self.v_max * s, scaled=None,
                       description=f"{out.description} (speeds x {s:.3g}: this car's top "
                       f"speed is {top_speed:.1f} m/s)")


#: Share of a car's top speed (motor speed limit) the fastest point of a manoeuvre may ask for.
TOP_SPEED_SHARE = 0.85


_REGISTRY: dict[str, Scenario] = {}


def register(scenario: Scenario) -> Scenario:
    """Add a scenario to the registry (names are unique)."""
    if scenario.name in _REGISTRY:
        raise ScenarioError(f"scenario {scenario.name!r} is already registered")
    _REGISTRY[scenario.name] = scenario
    return scenario
