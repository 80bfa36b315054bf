"""Manoeuvres defined in TOML files by the user.

A file holds one ``[scenario]`` table::

    [scenario]
    name = "fs-acceleration"
    description = "75 m acceleration event, full pedal at 0.2 s"
    duration = 5.0            # s
    vx0 = 0.5                 # initial speed (m/s)

    [scenario.driver]         # time tables [[t (s), value], ...], linear in between, held after
    throttle = [[0.0, 0.0], [0.2, 1.0]]   # pedal in [-1, 1] (negative: regenerative braking)
    brake = [[0.0, 0.0]]                  # hydraulic brake pedal in [0, 1]
    steering = [[0.0, 0.0]]               # road-wheel angle (rad)
    # or, instead of throttle and brake, a speed trace for a driver model (a PI on the speed):
    # speed = [[0.0, 10.0], [5.0, 25.0]]  # m/s

    [scenario.road]           # the fields of [road]: friction levels and steps
    mu = 1.0
    time_steps = [[3.0, 0.5, 0.5]]        # (t s, mu left, mu right)

    [scenario.controller]     # optional controller settings that belong to the manoeuvre
    esc = { kappa_init = 0.03 }

``wheelslip simulate my.toml`` runs a file; ``wheelslip scenarios`` lists the built-in manoeuvres
and the files in ``WHEELSLIP_SCENARIOS`` (directories or files, separated by ``:``), which can
then be run by name. A malformed file is refused with one line naming the file and the field.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from pydantic import Field, field_validator, model_validator

from ..config import StrictModel, read_toml, validate
from ..errors import ScenarioError
from ..rules import MAX_DURATION
from ..signals import DriverInput, Measurement
from ..vehicle.road import RoadConfig
from .driver import (
    Driver,
    LaneKeepingDriver,
    Profile,
    ProfileDriver,
    TorqueLimits,
    _pedal_to_torque,
)
from .scenario import Scenario

#: Environment variable with directories or files of user manoeuvres (``:``-separated).
ENV = "WHEELSLIP_SCENARIOS"

Table = list[tuple[float, float]]


def _table(v: Table, what: str, lo: float | None = None, hi: float | None = None) -> Table:
    if not v:
        raise ValueError(f"{what}: expected at least one [t, value] row")
    ts = [t for t, _ in v]
    if any(t < 0 for t in ts) or any(b <= a for a, b in zip(ts, ts[1:], strict=False)):
        raise ValueError(f"{what}: expected times >= 0 s, strictly increasing, got {ts}")
    for _, x in v:
        if (lo is not None and x < lo) or (hi is not None and x > hi):
            raise ValueError(f"{what}: expected values in [{lo:g}, {hi:g}], got {x:g}")
    return v


class DriverSpec(StrictModel):
    """``[scenario.driver]``: pedal and steering time tables, or a speed trace."""

    throttle: Table | None = Field(None, description="[[t s, pedal -1..1], ...]")
    brake: Table | None = Field(None, description="[[t s, hydraulic pedal 0..1], ...]")
    steering: Table | None = Field(None, description="[[t s, road-wheel angle rad], ...]")
    speed: Table | None = Field(None, description="[[t s, target speed m/s], ...]")
    kp: float = Field(0.5, gt=0.0, description="speed driver: pedal per m/s of speed error")
    ki: float = Field(0.5, ge=0.0, description="speed driver: pedal per m of integrated error")
    lane_keeping: bool = Field(False, description="the driver also steers the car back to its "
                               "lane (counter-steers), besides the steering table")

    @field_validator("throttle")
    @classmethod
    def _throttle(cls, v):
        return None if v is None else _table(v, "throttle", -1.0, 1.0)

    @field_validator("brake")
    @classmethod
    def _brake(cls, v):
        return None if v is None else _table(v, "brake", 0.0, 1.0)

    @field_validator("steering")
    @classmethod
    def _steering(cls, v):
        return None if v is None else _table(v, "steering", -0.6, 0.6)

    @field_validator("speed")
    @classmethod
    def _speed(cls, v):
        return None if v is None else _table(v, "speed", 0.0, 150.0)

    @model_validator(mode="after")
    def _one_kind(self) -> DriverSpec:
        if self.speed is not None and self.throttle is not None:
            raise ValueError("expected either throttle (pedal table) or speed (trace), not both")
        if self.speed is None and self.throttle is None:
            raise ValueError("expected a throttle table or a speed trace")
        return self


class ScenarioSpec(StrictModel):
    """``[scenario]`` of a user manoeuvre file."""

    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
    description: str = ""
    duration: float = Field(gt=0.0, le=MAX_DURATION, description="s")
    vx0: float = Field(0.5, ge=0.1, le=150.0, description="initial speed (m/s)")
    driver: DriverSpec
    road: RoadConfig = RoadConfig()
    controller: dict[str, Any] = Field(default_factory=dict)


@dataclass
class SpeedTraceDriver:
    """Driver model following a speed trace: a PI controller from the dashboard speed error to
    the pedal (negative: regenerative braking), with the integral clamped to the pedal range."""

    speed: Profile
    steering: Profile = field(default_factory=lambda: Profile.constant(0.0))
    brake: Profile = field(default_factory=lambda: Profile.constant(0.0))
    kp: float = 0.5  #: pedal per m/s
    ki: float = 0.5  #: pedal per (m/s * s)
    _limits: TorqueLimits | None = None
    _integral: float = 0.0
    _t_last: float = 0.0
    _out: DriverInput = field(default_factory=DriverInput)

    def reset(self, limits: TorqueLimits) -> None:
        self._limits, self._integral, self._t_last = limits, 0.0, 0.0

    def step(self, meas: Measurement) -> DriverInput:
        assert self._limits is not None, "reset() first"  # programming error, not user input
        err = self.speed(meas.t) - meas.vx_est
        dt = max(0.0, meas.t - self._t_last)
        self._t_last = meas.t
        if self.ki > 0:
            self._integral = min(1.0 / self.ki, max(-1.0 / self.ki, self._integral + err * dt))
        pedal = self.kp * err + self.ki * self._integral
        self._out.torque_request = _pedal_to_torque(pedal, self._limits)
        self._out.brake_pedal = min(1.0, max(0.0, self.brake(meas.t)))
        self._out.steering = self.steering(meas.t)
        return self._out


def _profile(table: Table | None) -> Profile:
    if table is None:
        return Profile.constant(0.0)
    return Profile(tuple(float(t) for t, _ in table), tuple(float(v) for _, v in table))


def _make_driver(spec: DriverSpec):
    driver: Driver
    if spec.speed is not None:
        driver = SpeedTraceDriver(_profile(spec.speed), _profile(spec.steering),
                                  _profile(spec.brake), kp=spec.kp, ki=spec.ki)
    else:
        driver = ProfileDriver(_profile(spec.throttle), _profile(spec.brake),
                               _profile(spec.steering))
    return LaneKeepingDriver(driver) if spec.lane_keeping else driver


def load_scenario_file(path: str | Path) -> Scenario:
    """The manoeuvre defined in the TOML file ``path``; ScenarioError (one line naming the file
    and the field) when it is malformed."""
    from ..errors import ConfigError

    p = Path(path)
    try:
        data = read_toml(p)
        if set(data) != {"scenario"}:
            raise ConfigError(f"{p}: expected one [scenario] table, got "
                              f"{', '.join(sorted(data)) or 'none'}")
        spec = validate(ScenarioSpec, data["scenario"], str(p), prefix="scenario.")
    except ConfigError as err:
        raise ScenarioError(str(err)) from None
    return Scenario(
        name=spec.name, description=spec.description or f"user manoeuvre ({p.name})",
        duration=spec.duration, vx0=spec.vx0, make_driver=partial(_make_driver, spec.driver),
        road=spec.road.model_dump(exclude_defaults=True), controller=spec.controller,
        paper=f"file {p}",
    )


def user_scenario_files() -> list[Path]:
    """The ``.toml`` files named by ``WHEELSLIP_SCENARIOS`` (files, or directories' files)."""
    files: list[Path] = []
    for part in filter(None, os.environ.get(ENV, "").split(os.pathsep)):
        p = Path(part)
        files += sorted(p.glob("*.toml")) if p.is_dir() else [p]
    return files


def user_scenarios() -> dict[str, Scenario]:
    """The manoeuvres of :func:`user_scenario_files`, by name."""
    out: dict[str, Scenario] = {}
    for f in user_scenario_files():
        s = load_scenario_file(f)
        if s.name in out:
            raise ScenarioError(f"{f}: scenario name {s.name!r} is already defined in "
                                f"{out[s.name].paper.removeprefix('file ')}")
        out[s.name] = s
    return out
