"""Vehicle-speed estimator of the controller: a scalar Kalman filter fusing the IMU's ``a_x``
with the wheel speeds that are plausible at this sample.

Per sample (``z_i = r omega_i`` the wheel speeds as road speeds, ``r`` the ECU's fixed radius)::

    predict   v <- v + Ts a_x,           P <- P + (Ts sigma_a)^2
    usable    front wheels: no hydraulic brake (brake pedal = 0)
              rear wheels:  |motor torque of the last sample| <= free_torque and no brake
    gate      a usable wheel is used if (z_i - v)^2 <= gate^2 (P + sigma_w^2) + (tol v)^2
    update    for each used wheel (sequential):  K = P/(P + sigma_w^2),
              v <- v + K (z_i - v),  P <- (1 - K) P
    recover   if usable wheels are rejected for ``recover_samples`` in a row and their gap to
              v held still meanwhile (the estimate drifted), v <- their mean; a gap that moved
              is a wheel still spinning up after a lock (start the count again)

A braked front wheel under-reads and a driven rear wheel over-reads by its slip, so neither is
trusted while that is so; the speed is then carried by the integrated acceleration, whose error
grows as ``P`` tells (``vx_var``). With the front wheels free the estimate follows them as the
paper's ``vx_est`` does, to within the filter's lag (a few samples).

Every wheel driven (``front_driven``, ``estimator.driven_wheels = "all"``): no wheel rolls free
under torque, so the axles bound the speed from one side instead (:func:`awd_update`,
:func:`bound_update`). A ground-speed sensor (``ground``), when the car has one, is fused last
with its own variance while its input is finite (:func:`ground_update`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

from .params import from_config, param


@dataclass(slots=True)
class SpeedParams:
    """Run-time parameters (compiled from EstimatorConfig, the radius model and Ts;
    :mod:`.params`)."""

    C_PREFIX: ClassVar[str] = "SPEED_"
    on: bool = param("1: estimate vx; 0: the front-wheel speed", cfg="estimator.enabled")
    Ts: float = param("sample time (s)")
    radius: float = param("rear rolling radius at the static load (m)", cfg="model.wheel_radius")
    load_rear: float = param("rear radius change per N of load (1/N)",
                             cfg="model.radius_per_load_rear")
    load_front: float = param("front radius change per N of load (1/N)",
                              cfg="model.radius_per_load_front")
    front_ratio: float = param("front over rear radius, static (-)",
                               cfg="model.front_radius_ratio")
    load_ax: float = param("load onto each rear wheel per m/s^2 (kg)", cfg="model.load_per_ax")
    aero_rear: float = param("downforce per rear wheel per (m/s)^2 (kg/m)",
                             cfg="model.downforce_rear")
    aero_front: float = param("the same per front wheel (kg/m)", cfg="model.downforce_front")
    per_speed2: float = param("radius growth per (m/s)^2 (s^2/m^2)",
                              cfg="model.radius_per_speed2")
    q: float = param("process variance per sample (m^2/s^2)")
    r: float = param("wheel-speed variance (m^2/s^2)")
    free_torque: float = param("rear wheels trusted below (N m)", cfg="estimator.free_torque")
    gate2: float = param("innovation gate squared (-)")
    tol2: float = param("relative gate tolerance squared (-)")
    recover_samples: int = param("gated samples before restart")
    front_driven: bool = param(
        "every wheel can be driven: the least slipping axle bounds the estimate", c=None)
    ground: bool = param("the car has a ground-speed sensor: fuse its input while finite",
                         cfg="estimator.ground_speed", c=None)
    r_ground: float = param("ground-speed sensor variance (m^2/s^2)")
    ground_delay: float = param(cfg="estimator.ground_speed_delay")
    settle_samples: int = param("samples in one torque direction before the wheels bound vx")
    bound_samples: int = param("samples an axle reads beyond the estimate before it bounds it")


@dataclass(slots=True)
class SpeedState:
    vx: float = 0.0  #: estimated speed (m/s)
    var: float = 0.0  #: its variance P (m^2/s^2)
    n_reject: int = 0  #: consecutive samples in which every usable wheel was rejected
    gap: float = 0.0  #: the usable wheels' mean minus the estimate when that count began (m/s)
    primed: bool = False
    #: the axles' road speeds of the last sample, front and rear (m/s; every wheel driven)
    z_prev: list[float] = field(default_factory=lambda: [0.0] * 2)
    direction: int = 0  #: +1 driven, -1 braked, 0 free or both, this sample (every wheel driven)
    n_direction: int = 0  #: samples since it changed, up to settle_samples
    n_beyond_front: int = 0  #: samples the front axle has read beyond the estimate, capped
    n_beyond_rear: int = 0  #: the same of the rear axle


def speed_params(cfg, model, Ts: float) -> SpeedParams:
    """Compile SpeedParams from an :class:`~wheelslip.control.config.EstimatorConfig` and the
    radius model of a :class:`~wheelslip.control.config.ModelConfig`."""
    return from_config(
        SpeedParams, {"estimator": cfg, "model": model}, Ts=Ts, q=(Ts * cfg.accel_noise) ** 2,
        r=cfg.wheel_noise**2, gate2=cfg.gate**2, tol2=cfg.gate_tolerance**2,
        recover_samples=int(round(cfg.recover_time / Ts)),
        front_driven=cfg.driven_wheels == "all", r_ground=cfg.ground_speed_noise**2,
        settle_samples=int(round(cfg.settle_time / Ts)),
        bound_samples=int(round(cfg.bound_time / Ts)),
    )


#: Speed at which the ECU's wheel radius holds at the rear static load (m/s).
RADIUS_SPEED = 30.0
#: Largest relative change of a rolling radius the load model applies (-): a tire's radius
#: moves well under 1 % over its load range; beyond, an implausible a_x or speed is at work.
RADIUS_CHANGE_MAX = 0.02


def _radius_change(per_load: float, load: float, vx: float, p: SpeedParams) -> float:
    """``per_load x load`` plus the growth with speed, within +-RADIUS_CHANGE_MAX (-)."""
    c = per_load * load + p.per_speed2 * (vx * vx - RADIUS_SPEED * RADIUS_SPEED)
    return RADIUS_CHANGE_MAX if c > RADIUS_CHANGE_MAX else (
        -RADIUS_CHANGE_MAX if c < -RADIUS_CHANGE_MAX else c)


def rear_radius(ax: float, vx: float, p: SpeedParams) -> float:
    """A rear wheel's rolling radius (m) under the load change ``m h a_x / (2 L)`` plus its
    downforce at ``vx`` (m/s): the tire's effective rolling radius shrinks as it is loaded (and
    grows with speed)."""
    return p.radius * (1.0 + _radius_change(p.load_rear, p.load_ax * ax + p.aero_rear * vx * vx,
                                            vx, p))


def front_radius(ax: float, vx: float, p: SpeedParams) -> float:
    """A front wheel's rolling radius (m), unloaded by ``a_x`` as the rear is loaded."""
    return p.radius * p.front_ratio * (
        1.0 + _radius_change(p.load_front, p.aero_front * vx * vx - p.load_ax * ax, vx, p))


def speed_update(
    state: SpeedState, w: tuple[float, float, float, float], ax: float, u_prev: float,
    brake: float, vx_front: float, r_front: float, r_rear: float, vg: float, p: SpeedParams,
) -> float:
    """One sample; returns the speed estimate (m/s). ``w``: wheel speeds FL, FR, RL, RR
    (rad/s); ``u_prev``: the motor torque commanded last sample (N m); ``vx_front``: the
    front-wheel speed, returned unchanged when the estimator is off; ``r_front``, ``r_rear``:
    the wheels' rolling radii this sample (m); ``vg``: the ground-speed sensor (m/s; not finite:
    the car has none)."""
    if not p.on:
        return vx_front
    if not state.primed:
        state.vx = vx_front
        state.var = p.r
        state.primed = True
    v = state.vx + p.Ts * ax
    var = state.var + p.q
    if p.front_driven:
        # one motor today; with a motor per wheel (or axle) driven is "any wheel's torque above
        # free_torque" and braked "any wheel's below -free_torque", and awd_update is unchanged
        driven = u_prev > p.free_torque
        braked = brake > 0.0 or u_prev < -p.free_torque
        awd_update(state, w, v, var, driven, braked, r_front, r_rear, p)
        return ground_update(state, vg, ax, p)
    front = brake <= 0.0
    rear = front and -p.free_torque <= u_prev <= p.free_torque
    if not front:  # no wheel is plausible: the integrated acceleration alone
        state.vx = v
        state.var = var
        state.n_reject = 0
        return ground_update(state, vg, ax, p)
    wheel_update(state, w, v, var, 4 if rear else 2, r_front, r_rear, p)
    return ground_update(state, vg, ax, p)


def wheel_update(
    state: SpeedState, w: tuple[float, float, float, float], v: float, var: float,
    n_usable: int, r_front: float, r_rear: float, p: SpeedParams,
) -> None:
    """The update with the first ``n_usable`` wheels (2: the front ones, 4: all), each gated,
    and the restart rule, from the prediction ``v`` (m/s), ``var`` (m^2/s^2); into ``state``."""
    n_used = 0
    zsum = 0.0
    gate2 = p.gate2
    tol2 = p.tol2 * v * v
    rn = p.r  # the wheels' noise variance, read once (the hot path)
    for k in range(n_usable):  # FL, FR, then RL, RR when free
        z = (r_front if k < 2 else r_rear) * w[k]
        zsum += z
        e = z - v
        s = var + rn
        if e * e <= gate2 * s + tol2:
            g = var / s
            v += g * e
            var -= g * var
            n_used += 1
    if n_used == 0:
        gap = zsum / n_usable - v
        if state.n_reject == 0:
            state.gap = gap
        state.n_reject += 1
        if state.n_reject >= p.recover_samples:
            moved = gap - state.gap
            if moved * moved <= gate2 * (var + rn) + tol2:
                # the wheels agree with each other over the whole count, the estimate does
                # not: it has drifted, restart from the wheels
                v = zsum / n_usable
                var = p.r
            # else the wheels are still coming up to speed (a lock released): count again
            state.n_reject = 0
    else:
        state.n_reject = 0
    state.vx = v
    state.var = var


def awd_update(
    state: SpeedState, w: tuple[float, float, float, float], v: float, var: float,
    driven: bool, braked: bool, r_front: float, r_rear: float, p: SpeedParams,
) -> None:
    """The update when every wheel can be driven, from the prediction ``v`` (m/s), ``var``
    (m^2/s^2); into ``state``. ``driven``: some wheel has drive torque beyond free_torque;
    ``braked``: some wheel has regen beyond it or the hydraulic brake. Free (neither): the four
    wheels as on a coasting car. Driven or braked alone: :func:`bound_update`. Each only once
    the situation held ``settle_samples`` in a row (before, the wheels may still slip as in the
    one before). Both, or settling: no wheel (a drive torque against the brakes leaves the
    slips' sign open)."""
    dv = v - state.vx  # the predicted change of the speed this sample
    d = 0
    if driven and not braked:
        d = 1
    elif braked and not driven:
        d = -1
    if d != state.direction:
        state.direction = d
        state.n_direction = 0
        state.n_beyond_front = 0  # the bounds' counts start again in the new direction
        state.n_beyond_rear = 0
    elif state.n_direction < p.settle_samples:
        state.n_direction += 1
    if driven and braked or state.n_direction < p.settle_samples:
        state.vx = v
        state.var = var
        state.n_reject = 0
    elif driven:
        bound_update(state, w, v, var, dv, 1.0, r_front, r_rear, p)
    elif braked:
        bound_update(state, w, v, var, dv, -1.0, r_front, r_rear, p)
    else:
        wheel_update(state, w, v, var, 4, r_front, r_rear, p)
    zp = state.z_prev
    zp[0] = 0.5 * r_front * (w[0] + w[1])
    zp[1] = 0.5 * r_rear * (w[2] + w[3])


def bound_update(
    state: SpeedState, w: tuple[float, float, float, float], v: float, var: float, dv: float,
    sign: float, r_front: float, r_rear: float, p: SpeedParams,
) -> None:
    """The axles as one-sided measurements (``sign`` +1: drive, -1: braking): a driven wheel
    turns at or above the car's speed and a braked one at or below, so only an axle (the mean
    of its two wheels: free of the yaw rate's inner and outer wheel) reading the car slower
    (drive) or faster (braking) than the estimate says something, once it has done so for
    ``bound_samples`` in a row (a wheel's torsional rebound after a lock crosses the car's
    speed for a few samples: at its turning point it changes with the car, and it had put an
    in-wheel car's estimate 0.05 m/s high at 1.6 m/s). It is fused with the axle's
    noise variance plus its squared gap to the least slipping axle (the slower in drive, the
    faster braking) plus its squared change beyond the car's predicted one ``dv`` (m/s) times
    RATE_WEIGHT (a wheel in a torsional swing, not in steady slip), gated; an axle gated for
    ``recover_samples`` in a row restarts the estimate at the least slipping axle. No such
    axle: the prediction stands (into ``state``)."""
    zf = 0.5 * r_front * (w[0] + w[1])
    zr = 0.5 * r_rear * (w[2] + w[3])
    zb = zf if sign * zf < sign * zr else zr  # the least slipping axle
    n_bound = 0
    n_used = 0
    gate2 = p.gate2
    tol2 = p.tol2 * v * v
    rn = 0.5 * p.r  # an axle's: the mean of two wheels
    zp = state.z_prev
    for k in range(2):
        z = zf if k == 0 else zr
        e = z - v
        n = state.n_beyond_front if k == 0 else state.n_beyond_rear
        n = (n + 1 if n < p.bound_samples else n) if sign * e < 0.0 else 0
        if k == 0:
            state.n_beyond_front = n
        else:
            state.n_beyond_rear = n
        if sign * e < 0.0 and n >= p.bound_samples:  # this axle bounds the speed (drive: below)
            n_bound += 1
            d = z - zb
            j = RATE_WEIGHT * (z - zp[k] - dv)  # its change beyond the car's this sample
            s = var + rn + d * d + j * j
            if e * e <= gate2 * s + tol2:
                g = var / s
                v += g * e
                var -= g * var
                n_used += 1
    if n_bound > 0 and n_used == 0:
        state.n_reject += 1
        if state.n_reject >= p.recover_samples:
            # beyond the bound for the whole count: the estimate drifted where the car cannot
            # be (a wheel still spinning up after a lock is on the bound's inside, never here)
            v = zb
            var = p.r
            state.n_reject = 0
    else:
        state.n_reject = 0
    state.vx = v
    state.var = var


#: Weight of a wheel's change beyond the car's predicted one in its bound's variance (-).
RATE_WEIGHT = 10.0


def ground_update(state: SpeedState, vg: float, ax: float, p: SpeedParams) -> float:
    """The ground-speed sensor's update of ``state`` when the car has one and ``vg`` (m/s) is
    finite (a dropout is not a fault: the wheels and a_x carry on): its reading
    carried over its delay by ``a_x`` (m/s^2), with its variance; returns the estimate (m/s)."""
    v = state.vx
    if p.ground and math.isfinite(vg):
        var = state.var
        g = var / (var + p.r_ground)
        v += g * (vg + p.ground_delay * ax - v)
        state.vx = v
        state.var = var - g * var
    return v
