"""Range and rate plausibility of the controller's inputs: a finite value that no car can
produce takes the bad-input path as a non-finite one does (:func:`.supervisor.bad_input`).

Per sample, each limit from the car (``[controller.plausibility]``, derived by
:mod:`wheelslip.setup.derive`)::

    |omega_i|            <= wheel_speed_max        no wheel faster than the motor's top speed allows
    |omega_i - omega_i'| <= wheel_step_max n       nor faster in speed than its torques can spin it
                                                   (omega_i' the last plausible one, n samples ago)
    |v_x|                <= speed_max              the front-wheel speed at that wheel speed
    |a_x|, |a_y|         <= accel_max              beyond ~3 g it is not acceleration
    |r|                  <= yaw_rate_max,  |delta| <= steering_max,  brake in [0, 1]

A rejected sample leaves every filter and estimator as it was (the stack returns before any of
them runs), so one bad value cannot disturb a state, nor make one non-finite.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from .params import from_config, param
from .supervisor import INT32_MAX

#: The brake pedal's range, with this much beyond 0 and 1 taken as rounding (-).
PEDAL_TOLERANCE = 0.01


@dataclass(slots=True)
class PlausibilityParams:
    """Run-time limits (compiled from PlausibilityConfig and Ts; :mod:`.params`)."""

    C_PREFIX: ClassVar[str] = "PLAUS_"
    on: bool = param("1: check the inputs' ranges and the wheels' rate",
                     cfg="plausibility.enabled")
    wheel_speed_max: float = param("largest |wheel speed| (rad/s)",
                                   cfg="plausibility.wheel_speed_max")
    wheel_step_max: float = param("largest wheel-speed step (rad/s)")
    speed_max: float = param("largest |vx_est| (m/s)")
    accel_max: float = param("largest |a_x|, |a_y| (m/s^2)", cfg="plausibility.accel_max")
    yaw_rate_max: float = param("largest |yaw rate| (rad/s)", cfg="plausibility.yaw_rate_max")
    steering_max: float = param("largest |steering| (rad)", cfg="plausibility.steering_max")


@dataclass(slots=True)
class PlausibilityState:
    """The last plausible wheel speeds and how many samples ago they came."""

    w_prev: list[float] = field(default_factory=lambda: [0.0] * 4)  #: FL, FR, RL, RR (rad/s)
    n_since: int = 0  #: samples since w_prev (0: none yet)


def plausibility_params(cfg, radius: float, Ts: float) -> PlausibilityParams:
    """Compile PlausibilityParams from a PlausibilityConfig, the ECU's radius (m) and Ts (s)."""
    return from_config(
        PlausibilityParams, {"plausibility": cfg}, wheel_step_max=cfg.wheel_accel_max * Ts,
        speed_max=cfg.wheel_speed_max * radius,
    )


def _within(x: float, limit: float) -> bool:
    return -limit <= x <= limit


def plausible(
    state: PlausibilityState, w: list[float], vx: float, ax: float, ay: float, brake: float,
    yaw: float, steer: float, p: PlausibilityParams,
) -> bool:
    """True if every input is one a car can produce (finite inputs assumed); a plausible
    sample's wheel speeds become the reference of the next rate check."""
    if not p.on:
        return True
    ok = (_within(vx, p.speed_max) and _within(ax, p.accel_max) and _within(ay, p.accel_max)
          and _within(yaw, p.yaw_rate_max) and _within(steer, p.steering_max)
          and -PEDAL_TOLERANCE <= brake <= 1.0 + PEDAL_TOLERANCE)
    step = p.wheel_step_max * state.n_since
    for k in range(4):
        if not _within(w[k], p.wheel_speed_max):
            ok = False
        elif state.n_since > 0 and not _within(w[k] - state.w_prev[k], step):
            ok = False
    if ok:
        for k in range(4):
            state.w_prev[k] = w[k]
        state.n_since = 1
    elif 0 < state.n_since < INT32_MAX:
        state.n_since += 1
    return ok
