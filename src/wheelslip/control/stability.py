"""Stability layer: a torque cap that keeps the car when grip is exceeded, independent of the
optimal-slip estimate (as production traction control layers a yaw-stability function over the
slip controller).

Per sample, from signals every ECU has (yaw rate ``r``, lateral acceleration ``a_y``, steering
``delta``, speed ``v_x`` and the rear slips)::

    r_ref    = v_x delta / (L + K_us v_x^2)              steady-state bicycle model (rad/s)
    r_f     <- r_f + Ts/tau_r (r_ref - r_f)              the car's yaw response lag
    r_c      = r_ref if |r_ref| > |r_f| (same sign), else r_f   the reference compared with
    beta    <- beta + Ts (a_y / v_x - r) - Ts/tau (beta - beta_ss)   kinematic sideslip, its
               integral leaking toward the rear axle's steady state (0 without a tire model)
    beta_ss  = b r / v_x - m a_y a / (L C_r),  C_r = C_0 (1 + c_1 x + c_2 x^2),
               x = min(q v_x^2, 2)   the rear downforce per wheel over its static load
    alpha_r  = beta - b r / v_x                          rear-axle slip angle estimate (rad)
    e_r      = |r| - |r_c|   (|r| if r and r_c differ in sign)    oversteer yaw rate (rad/s)
    e_p     <- e_p + Ts/tau_r (|r| - |a_y| / v_x - e_p)   with path_yaw_check: rotating faster
    e_r      = max(e_r, e_p)                             than the path turns (sideslip rate)
    x        = max(0, e_r/r_tol - 1) + max(0, |alpha_r|/alpha_max - 1)
               + max(0, max|kappa_rear|/kappa_max - 1)   normalised excess (-)
    target   = clip(1 - cut_gain x, 0, 1)
    scale   <- target if target < scale, else min(target, scale + Ts recover_rate)

The motor torque (drive and regen alike: regen on the rear axle destabilises as drive does) is
then kept within ``scale`` times the torque limits, whether the slip controller or the driver
commands it. Cuts are immediate, recovery is rate limited. Below ``v_min`` the layer only lets the
sideslip estimate decay (the kinematic relations divide by ``v_x``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..rules import DOWNFORCE_SHARE_MAX
from .params import from_config, param
from .supervisor import GRAVITY


@dataclass(slots=True)
class StabilityParams:
    """Run-time parameters (compiled from StabilityConfig, the car and Ts; :mod:`.params`)."""

    C_PREFIX: ClassVar[str] = "STAB_"
    on: bool = param("1: the layer caps the torque", cfg="stability.enabled")
    Ts: float = param("sample time (s)")
    wheelbase: float = param("wheelbase L (m)")
    cg_to_rear: float = param("CoG to rear axle b (m)")
    understeer: float = param("understeer gradient K_us (rad s^2/m)",
                              cfg="stability.understeer_gradient")
    v_min: float = param("layer inactive below this speed (m/s)", cfg="stability.v_min")
    leak: float = param("Ts / tau of the sideslip integrator (-)")
    lag: float = param("Ts / tau of the yaw-rate reference (-)")
    yaw_tol: float = param("tolerated oversteer yaw rate (rad/s)",
                           cfg="stability.yaw_rate_tolerance")
    alpha_max: float = param("tolerated rear slip angle (rad)", cfg="stability.rear_slip_angle_max")
    kappa_max: float = param("tolerated rear slip magnitude (-)", cfg="stability.rear_slip_max")
    cut_gain: float = param("torque fraction cut per unit excess (-)", cfg="stability.cut_gain")
    recover: float = param("torque scale given back per sample (-)")
    path_check: bool = param("1: also the yaw rate beyond the path's",
                             cfg="stability.path_yaw_check")
    rear_mass: float = param("mass the rear axle turns, m a / L (kg)")
    k_rear: float = param("rear cornering stiffness at the static load (N/rad; 0: beta_ss 0)",
                          cfg="model.cornering_stiffness_rear")
    k_load: float = param("its change with the downforce share c_1 (-)",
                          cfg="model.cornering_stiffness_load1")
    k_load2: float = param("c_2 (-)", cfg="model.cornering_stiffness_load2")
    aero_share: float = param("rear downforce per wheel over its static load, per (m/s)^2 q "
                              "(s^2/m^2)")


@dataclass(slots=True)
class StabilityState:
    """Memory of the layer and its diagnostics."""

    beta: float = 0.0  #: kinematic sideslip estimate (rad)
    r_ref: float = 0.0  #: yaw-rate reference r_f (rad/s)
    scale: float = 1.0  #: torque scale in [0, 1]
    yaw_error: float = 0.0  #: oversteer yaw rate e_r of the last sample (rad/s)
    path_error: float = 0.0  #: lagged |r| - |a_y| / v_x (rad/s)


def stability_params(cfg, model, Ts: float) -> StabilityParams:
    """Compile StabilityParams from a :class:`~wheelslip.control.config.StabilityConfig` and
    the car of a :class:`~wheelslip.control.config.ModelConfig`."""
    rear_mass = model.mass * (model.wheelbase - model.cg_to_rear) / model.wheelbase
    return from_config(
        StabilityParams, {"stability": cfg, "model": model}, Ts=Ts, wheelbase=model.wheelbase,
        cg_to_rear=model.cg_to_rear, leak=Ts / cfg.sideslip_time_constant,
        lag=Ts / cfg.yaw_response_time_constant, recover=cfg.recover_rate * Ts,
        rear_mass=rear_mass, aero_share=model.downforce_rear / (0.5 * GRAVITY * rear_mass),
    )


def steady_sideslip(vx: float, ay: float, r: float, p: StabilityParams) -> float:
    """The rear axle's steady-state sideslip (rad) at ``vx`` (m/s, above v_min), ``ay``
    (m/s^2) and ``r`` (rad/s): its slip angle carries the rear's share of ``m a_y`` on the
    cornering stiffness under the downforce; 0 without a tire model (``k_rear`` 0)."""
    if p.k_rear <= 0.0:
        return 0.0
    x = p.aero_share * vx * vx
    x = DOWNFORCE_SHARE_MAX if x > DOWNFORCE_SHARE_MAX else x
    c = p.k_rear * (1.0 + x * (p.k_load + x * p.k_load2))
    return p.cg_to_rear * r / vx - p.rear_mass * ay / c


def yaw_rate_reference(vx: float, steering: float, wheelbase: float, understeer: float) -> float:
    """Steady-state yaw rate (rad/s) the steering angle (rad) asks for at speed ``vx`` (m/s)."""
    return vx * steering / (wheelbase + understeer * vx * vx)


def stability_update(
    state: StabilityState, vx: float, ay: float, r: float, steering: float, kl: float,
    kr: float, p: StabilityParams,
) -> float:
    """One sample; returns the torque scale in [0, 1] (1 while the layer is off)."""
    if not p.on:
        return 1.0
    if vx > p.v_min:
        state.beta += p.Ts * (ay / vx - r) - p.leak * (state.beta - steady_sideslip(vx, ay, r, p))
        r_ss = yaw_rate_reference(vx, steering, p.wheelbase, p.understeer)
        state.r_ref += p.lag * (r_ss - state.r_ref)
        rr = state.r_ref
        # the car's yaw rate lies between the steady-state and the lagged reference while it
        # follows the steering (a quicker car leads the lag at turn-in): the larger one counts
        if r_ss * rr >= 0.0 and (r_ss if r_ss >= 0.0 else -r_ss) > (rr if rr >= 0.0 else -rr):
            rr = r_ss
        ar = r if r >= 0.0 else -r
        e = ar - (rr if rr >= 0.0 else -rr) if r * rr >= 0.0 else ar
        if p.path_check:
            # the car rotating faster than its path turns, |r| - |a_y| / v_x (the sideslip
            # rate): its rear sliding out, whatever the steering asks for (on low grip the
            # steering's reference is far above the yaw rate the grip allows and hides it);
            # lagged as the yaw reference, so a turn-in's sideslip rate stays below tolerance
            ep = ar - (ay if ay >= 0.0 else -ay) / vx
            state.path_error += p.lag * (ep - state.path_error)
            if state.path_error > e:
                e = state.path_error
        alpha = state.beta - p.cg_to_rear * r / vx
        ka = kl if kl >= 0.0 else -kl
        kb = kr if kr >= 0.0 else -kr
        xe = e / p.yaw_tol - 1.0  # normalised excesses (inlined: this runs every sample)
        xa = (alpha if alpha >= 0.0 else -alpha) / p.alpha_max - 1.0
        xk = (ka if ka > kb else kb) / p.kappa_max - 1.0
        x = ((xe if xe > 0.0 else 0.0) + (xa if xa > 0.0 else 0.0)) + (xk if xk > 0.0 else 0.0)
    else:
        state.beta -= p.leak * state.beta
        if -1e-12 < state.beta < 1e-12:  # the leak would stick at a subnormal (slow maths)
            state.beta = 0.0
        e = 0.0
        x = 0.0
    state.yaw_error = e
    target = 1.0 - p.cut_gain * x
    target = 0.0 if target < 0.0 else target
    if target < state.scale:
        state.scale = target
    else:
        s = state.scale + p.recover
        state.scale = target if s > target else s
    return state.scale
