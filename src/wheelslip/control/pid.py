"""PID slip controller of the paper's baseline [will1998sliding].

Parallel form on the slip error ``e = kappa_ref - kappa`` (signed, paper definitions; the same sign
works in traction and braking because more torque always means more signed slip)::

    D(k) = (tau_d D(k-1) - kd (kappa(k) - kappa(k-1))) / (tau_d + Ts)   (filtered, on measurement)
    v    = kp e + I + D
    u    = sat(v)                    (torque and rate limits, applied by the caller's limiter)
    I   <- I + Ts ki e + Ts/t_track (u - v)    (back-calculation anti-windup, Astrom & Hagglund)

Bumpless activation: ``I`` is set so that ``v`` equals the torque applied when control starts.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .params import from_config, param


@dataclass(slots=True)
class PIDParams:
    """Run-time PID parameters (compiled from PIDConfig and Ts; :mod:`.params`)."""

    C_PREFIX: ClassVar[str] = "PID_"
    Ts: float = param("sample time (s)")
    kp: float = param("proportional gain (N m)", cfg="pid.kp")
    ki: float = param("integral gain (N m/s)", cfg="pid.ki")
    kd: float = param("derivative gain (N m s)", cfg="pid.kd")
    tau_d: float = param("derivative filter time constant (s)", cfg="pid.tau_d")
    t_track: float = param("anti-windup tracking time (s)", cfg="pid.t_track")
    v_low: float = param("PID: below this speed its slips are scaled (m/s)", cfg="pid.low_speed")


@dataclass(slots=True)
class PIDState:
    integ: float = 0.0
    deriv: float = 0.0
    kappa_prev: float = 0.0


def pid_params(cfg, Ts: float) -> PIDParams:
    return from_config(PIDParams, {"pid": cfg}, Ts=Ts)


def pid_start(state: PIDState, kappa: float, kappa_ref: float, u0: float, p: PIDParams) -> None:
    """Bumpless start: the first output equals ``u0`` (N m) when the error does not change."""
    state.deriv = 0.0
    state.kappa_prev = kappa
    state.integ = u0 - p.kp * (kappa_ref - kappa)


def pid_output(state: PIDState, kappa: float, kappa_ref: float, p: PIDParams) -> float:
    """Unsaturated PID output ``v`` (N m); updates the derivative filter."""
    state.deriv = (p.tau_d * state.deriv - p.kd * (kappa - state.kappa_prev)) / (p.tau_d + p.Ts)
    state.kappa_prev = kappa
    return p.kp * (kappa_ref - kappa) + state.integ + state.deriv


def pid_integrate(
    state: PIDState, kappa: float, kappa_ref: float, v: float, u: float, p: PIDParams
) -> None:
    """Integrator update with back-calculation from the applied torque ``u`` (N m)."""
    state.integ += p.Ts * p.ki * (kappa_ref - kappa) + p.Ts / p.t_track * (u - v)
