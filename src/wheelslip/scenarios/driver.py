"""Driver models: what the driver asks for (pedals and steering) as the run goes on.

A driver works in pedal units and is turned into torque by the car's limits: ``throttle`` in
[-1, 1] (negative asks for regenerative braking through the motor), ``brake`` in [0, 1] (the
hydraulic brakes) and ``steering`` (rad, road-wheel angle). Drivers see the ECU's measurement, as a
real driver sees the dashboard speed, never the ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..signals import DriverInput, Measurement


@dataclass(frozen=True)
class TorqueLimits:
    """Motor torque the driver's pedal maps onto (N m, both positive)."""

    drive: float
    regen: float


class Driver(Protocol):
    def reset(self, limits: TorqueLimits) -> None: ...

    def step(self, meas: Measurement) -> DriverInput: ...


def _pedal_to_torque(throttle: float, limits: TorqueLimits) -> float:
    """Throttle in [-1, 1] to motor torque request (N m)."""
    throttle = min(1.0, max(-1.0, throttle))
    return throttle * (limits.drive if throttle >= 0.0 else limits.regen)


@dataclass(frozen=True)
class Profile:
    """Piecewise-linear signal of time: breakpoints ``t`` (s, increasing), values held outside."""

    t: tuple[float, ...]
    value: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.t) != len(self.value) or not self.t:
            raise ValueError("Profile: t and value must be non-empty and of equal length")
        if any(b < a for a, b in zip(self.t, self.t[1:], strict=False)):
            raise ValueError(f"Profile: breakpoints must be non-decreasing, got {self.t}")

    @classmethod
    def constant(cls, value: float) -> Profile:
        return cls((0.0,), (value,))

    @classmethod
    def steps(cls, *points: tuple[float, float], ramp: float = 0.15) -> Profile:
        """Step changes ``(t_i, v_i)``: the value becomes v_i at t_i over a ``ramp`` (s) transition.

        The first point gives the initial value.
        """
        ts: list[float] = [points[0][0]]
        vs: list[float] = [points[0][1]]
        for t_i, v_i in points[1:]:
            ts += [t_i, t_i + ramp]
            vs += [vs[-1], v_i]
        return cls(tuple(ts), tuple(vs))

    def __call__(self, t: float) -> float:
        return float(np.interp(t, self.t, self.value))


@dataclass
class ProfileDriver:
    """Open-loop driver following time profiles of throttle, brake and steering."""

    throttle: Profile = field(default_factory=lambda: Profile.constant(0.0))
    brake: Profile = field(default_factory=lambda: Profile.constant(0.0))
    steering: Profile = field(default_factory=lambda: Profile.constant(0.0))
    _limits: TorqueLimits | None = None
    _out: DriverInput = field(default_factory=DriverInput)

    def reset(self, limits: TorqueLimits) -> None:
        self._limits = limits

    def step(self, meas: Measurement) -> DriverInput:
        assert self._limits is not None, "reset() first"  # programming error, not user input
        t = meas.t
        self._out.torque_request = _pedal_to_torque(self.throttle(t), self._limits)
        self._out.brake_pedal = min(1.0, max(0.0, self.brake(t)))
        self._out.steering = self.steering(t)
        return self._out


@dataclass
class SpeedCycleDriver:
    """Repeated full acceleration and full regenerative braking between two speeds.

    Accelerates with ``throttle`` until the dashboard speed reaches ``v_high`` (m/s), then brakes
    with ``-regen`` until it falls to ``v_low``, and so on (the paper's ESC manoeuvre).
    """

    v_low: float = 20.0
    v_high: float = 60.0
    throttle: float = 1.0
    regen: float = 1.0
    accelerating: bool = True
    _limits: TorqueLimits | None = None
    _accel0: bool = True
    _out: DriverInput = field(default_factory=DriverInput)

    def __post_init__(self) -> None:
        self._accel0 = self.accelerating

    def reset(self, limits: TorqueLimits) -> None:
        self._limits = limits
        self.accelerating = self._accel0

    def step(self, meas: Measurement) -> DriverInput:
        assert self._limits is not None, "reset() first"
        v = meas.vx_est
        if self.accelerating and v >= self.v_high:
            self.accelerating = False
        elif not self.accelerating and v <= self.v_low:
            self.accelerating = True
        pedal = self.throttle if self.accelerating else -self.regen
        self._out.torque_request = _pedal_to_torque(pedal, self._limits)
        self._out.brake_pedal = 0.0
        self._out.steering = 0.0
        return self._out


#: The lane-keeping driver's preview: it aims at the lane centre this far ahead (s of travel, and
#: at least LANE_PREVIEW_MIN m), steers a car of LANE_WHEELBASE (m) by pure pursuit, and its
#: hands follow with a first-order lag of LANE_LAG (s) (a person's neuromuscular lag).
LANE_PREVIEW_TIME = 0.8
LANE_PREVIEW_MIN = 4.0
LANE_WHEELBASE = 2.0
LANE_LAG = 0.15


@dataclass
class LaneKeepingDriver:
    """A driver who holds the lane: ``inner``'s pedals and steering, plus the steering that
    brings the car back to the lane centre, from the heading and the offset the driver tracks
    (the measured yaw rate and dashboard speed integrated, as a person sees the car turn and
    drift): pure pursuit of the point :data:`LANE_PREVIEW_TIME` ahead, curvature
    ``2 e / d^2``, through a lag of :data:`LANE_LAG`. A split-friction launch needs one: its
    drive forces turn the car, and any driver counter-steers."""

    inner: Driver
    _psi: float = 0.0
    _y: float = 0.0
    _delta: float = 0.0
    _t: float = 0.0

    def reset(self, limits: TorqueLimits) -> None:
        self.inner.reset(limits)
        self._psi = self._y = self._delta = self._t = 0.0

    def step(self, meas: Measurement) -> DriverInput:
        out = self.inner.step(meas)
        dt = meas.t - self._t
        self._t = meas.t
        v = max(meas.vx_est, 0.0)
        if dt > 0.0 and np.isfinite(meas.yaw_rate) and np.isfinite(v):
            self._psi += dt * meas.yaw_rate
            self._y += dt * v * float(np.sin(self._psi))
            d = max(LANE_PREVIEW_MIN, LANE_PREVIEW_TIME * v)
            e = self._y + d * float(np.sin(self._psi))  # the lane centre's offset d ahead
            target = -float(np.arctan(LANE_WHEELBASE * 2.0 * e / (d * d)))
            self._delta += (target - self._delta) * min(1.0, dt / LANE_LAG)
        out.steering = out.steering + self._delta
        return out
