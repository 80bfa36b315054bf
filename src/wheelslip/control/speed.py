"""Vehicle-speed estimator of the controller: a scalar Kalman filter fusing the IMU's ``a_x``
with the wheel speeds that are plausible at this sample.

Per sample (``z_i = r omega_i`` the wheel speeds as road speeds, ``r`` the ECU's fixed radius)::

    predict   v <- v + Ts a_x,           P <- P + (Ts sigma_a)^2
    usable    front wheels: no hydraulic brake (brake pedal = 0)
              rear wheels:  |motor torque of the last sample| <= free_torque and no brake
    gate      a usable wheel is used if (z_i - v)^2 <= gate^2 (P + sigma_w^2) + (tol v)^2
    update    for each used wheel (sequential):  K = P/(P + sigma_w^2),
              v <- v + K (z_i - v),  P <- (1 - K) P
    recover   if usable wheels are rejected for ``recover_samples`` in a row, v <- their mean

A braked front wheel under-reads and a driven rear wheel over-reads by its slip, so neither is
trusted while that is so; the speed is then carried by the integrated acceleration, whose error
grows as ``P`` tells (``vx_var``). With the front wheels free the estimate follows them as the
paper's ``vx_est`` does, to within the filter's lag (a few samples).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(slots=True)
class SpeedParams:
    """Run-time parameters (compiled from EstimatorConfig, the radius and Ts)."""

    on: bool
    Ts: float
    radius: float  #: fixed wheel radius (m)
    q: float  #: (Ts sigma_a)^2 (m^2/s^2)
    r: float  #: sigma_w^2 (m^2/s^2)
    free_torque: float  #: (N m)
    gate2: float  #: gate^2 (-)
    tol2: float  #: tol^2 (-)
    recover_samples: int


@dataclass(slots=True)
class SpeedState:
    vx: float = 0.0  #: estimated speed (m/s)
    var: float = 0.0  #: its variance P (m^2/s^2)
    n_reject: int = 0  #: consecutive samples in which every usable wheel was rejected
    primed: bool = False


def speed_params(cfg, radius: float, Ts: float) -> SpeedParams:
    """Compile SpeedParams from an :class:`~wheelslip.control.config.EstimatorConfig`."""
    return SpeedParams(
        cfg.enabled, Ts, radius, (Ts * cfg.accel_noise) ** 2, cfg.wheel_noise**2,
        cfg.free_torque, cfg.gate**2, cfg.gate_tolerance**2, int(round(cfg.recover_time / Ts)),
    )


def speed_update(
    state: SpeedState, w: tuple[float, float, float, float], ax: float, u_prev: float,
    brake: float, vx_front: float, p: SpeedParams,
) -> float:
    """One sample; returns the speed estimate (m/s). ``w``: wheel speeds FL, FR, RL, RR
    (rad/s); ``u_prev``: the motor torque commanded last sample (N m); ``vx_front``: the
    front-wheel speed, returned unchanged when the estimator is off."""
    if not p.on:
        return vx_front
    r = p.radius
    if not state.primed:
        state.vx = vx_front
        state.var = p.r
        state.primed = True
    v = state.vx + p.Ts * ax
    var = state.var + p.q
    front = brake <= 0.0
    rear = front and -p.free_torque <= u_prev <= p.free_torque
    if not front:  # no wheel is plausible: the integrated acceleration alone
        state.vx = v
        state.var = var
        state.n_reject = 0
        return v
    n_usable = 4 if rear else 2
    n_used = 0
    zsum = 0.0
    gate2 = p.gate2
    tol2 = p.tol2 * v * v
    rn = p.r  # the wheels' noise variance, read once (the hot path)
    for k in range(n_usable):  # FL, FR, then RL, RR when free
        z = r * w[k]
        zsum += z
        e = z - v
        s = var + rn
        if e * e <= gate2 * s + tol2:
            g = var / s
            v += g * e
            var -= g * var
            n_used += 1
    if n_used == 0:
        state.n_reject += 1
        if state.n_reject >= p.recover_samples:  # the estimate has drifted: restart from the wheels
            v = zsum / n_usable
            var = p.r
            state.n_reject = 0
    else:
        state.n_reject = 0
    state.vx = v
    state.var = var
    return v
