"""Activation and driver arbitration shared by the MPC and PID stacks (paper section 'Results').

* Direction ``d``: +1 (traction) when the driver requests ``torque_request > deadband``, -1
  (regenerative braking) when ``< -deadband``, 0 otherwise.
* On: a rear wheel's estimated slip (paper definition, wheel speeds and ``vx_est`` with a fixed
  radius) exceeds the reference in the direction of the request, ``d kappa_i > |kappa_ref|``, and
  ``vx_est >= v_min``; with ``activation = "predictive"`` also when the slip extrapolated over
  the loop's delay (``anticipation``) does, and for ``handover_time`` after such a start the
  output is held to the driver's request instead of handing back. Bumpless: the controller's
  ``u(k-1)`` is set to the driver's (limited) request.
* Off: the driver asks for less torque than the controller gives (``d T_req < d u``; the driver's
  request is then output, so the hand-back is continuous), the request changes direction or goes
  neutral, or ``vx_est < v_min``.
* Controller output: rate limit ``|u - u(k-1)| <= rate_max Ts``, torque limits, and kept on the
  driver's side of zero (``d u >= 0``), except under hydraulic braking, where up to
  ``counter_torque`` of drive torque may keep the rear wheels from locking (the direction is then
  braking even with a neutral motor request; 0 restores the paper's rule). The limited torque
  is stored as ``u(k-1)`` (anti-windup of the delta-form MPC).
* Bad input (any non-finite field that the stack reads): hold the last torque for
  ``hold_samples`` samples if control was active, then hand control to the driver
  (``active = False``, torque = limited driver request, 0 if that request is itself non-finite).
  Never NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .params import from_config, param

MODE_DRIVER = 0  #: driver's request passed through (limited)
MODE_ACTIVE = 1  #: slip control overrides the driver
MODE_HOLD = 2  #: bad input while active: last torque held
MODE_FAULT = 3  #: bad input: control handed to the driver
MODE_NAMES = ("driver", "active", "hold", "fault")
INT32_MAX = 2**31 - 1  #: sample counters saturate here (they are int32_t in the exported C)
GRAVITY = 9.81  #: m/s^2
MAX_DELAY_SAMPLES = 10_000_000  #: longer delays than this many samples count as "never"


def samples_until(delay: float, ts: float) -> int:
    """The number of active samples after which ``t_active >= delay`` holds, ``t_active`` being
    the double sum ``fl(fl(0 + Ts) + Ts) ...`` of one ``Ts`` per active sample: the first ``n``
    whose sum reaches ``delay``, found by the same summation. The stack counts samples (an int)
    and compares with it, which decides as the time sum does, also in float arithmetic, where
    the sum of Ts drifts by whole samples. INT32_MAX (never, in practice) for a non-finite
    delay or one above MAX_DELAY_SAMPLES samples."""
    if not math.isfinite(delay) or delay / ts > MAX_DELAY_SAMPLES:
        return INT32_MAX
    t, n = 0.0, 0
    while not t >= delay:
        t += ts
        n += 1
    return n


@dataclass(slots=True)
class SupervisorParams:
    """Run-time supervisor parameters (compiled from the model, limits and supervisor
    configuration; :mod:`.params`)."""

    Ts: float = param("sample time (s)", cfg="model.Ts")
    v_min: float = param(cfg="supervisor.v_min")
    deadband: float = param(cfg="supervisor.torque_deadband")
    hold_samples: int = param("samples the torque is held on bad input",
                              cfg="supervisor.hold_samples")
    torque_min: float = param("most negative torque (N m)", cfg="limits.torque_min")
    torque_max: float = param("largest torque (N m)", cfg="limits.torque_max")
    gear: float = param("motor-to-wheel gear ratio (-)", cfg="model.gear_ratio")
    power_max: float = param("motor drive power limit (W), 0: none", cfg="limits.power_max")
    regen_power_max: float = param("regenerative power limit (W), 0: none",
                                   cfg="limits.regen_power_max")
    du_max: float = param("rate limit per sample (N m)")
    counter: float = param("drive torque allowed against the hydraulic brakes (N m)")
    lead: float = param("predictive activation: slip extrapolated this many samples")
    lead_v_min: float = param(cfg="supervisor.anticipation_v_min")
    handover_samples: int = param(
        "output held to the request for this many samples after a start")
    keep_flip: bool = param("1: a direction flip under control keeps control")
    road_start: bool = param("1: a request passes at once up to the road's torque")
    road_rate: float = param("Ts / tau of the road-torque memory (-)")
    road_settle: int = param("samples after a start before it follows")
    road_prior: float = param("torque passed at once, road unknown (N m)")
    ramp: float = param("rise per sample beyond the road's torque (N m)")
    ramp_samples: int = param("samples of the reference ramp after a start")
    launch_slip: float = param("least slip speed of the traction reference (m/s)",
                               cfg="supervisor.launch_slip_speed")
    launch_kappa_max: float = param("largest slip of that floor (-)",
                                    cfg="supervisor.launch_slip_max")
    launch_fade: float = param("speed at which that floor reaches 0 (m/s; 0: held)",
                               cfg="supervisor.launch_slip_fade_speed")
    feed_forward: float = param("share of the road's torque after a start (-)")


@dataclass(slots=True)
class SupervisorState:
    active: bool = False
    direction: float = 0.0
    t_active: float = 0.0  #: time since activation (s)
    n_active: int = 0  #: samples since activation (the delay rules count these)
    u_prev: float = 0.0
    fault_count: int = 0
    mode: int = MODE_DRIVER
    have_prev: bool = False
    kl_prev: float = 0.0  #: rear-left slip of the last sample (-)
    kr_prev: float = 0.0  #: rear-right slip of the last sample (-)
    k_start: float = 0.0  #: slip at the last start, a magnitude of its direction (-)
    road_drive: float = 0.0  #: torque the road carried under control in traction (N m; 0 unknown)
    road_brake: float = 0.0  #: its magnitude in braking (N m; 0 unknown)


def supervisor_params(cfg_model, cfg_limits, cfg_sup) -> SupervisorParams:
    predictive = cfg_sup.activation == "predictive"
    controlled = cfg_sup.handover == "controlled"
    Ts = cfg_model.Ts
    return from_config(
        SupervisorParams, {"model": cfg_model, "limits": cfg_limits, "supervisor": cfg_sup},
        du_max=cfg_limits.rate_max * Ts,
        counter=min(cfg_sup.counter_torque, cfg_limits.torque_max),
        lead=cfg_sup.anticipation / Ts if predictive else 0.0,
        handover_samples=samples_until(cfg_sup.handover_time if predictive else 0.0, Ts),
        keep_flip=controlled, road_start=controlled, road_rate=Ts / cfg_sup.road_memory_time,
        road_settle=samples_until(cfg_sup.road_memory_settle, Ts),
        road_prior=road_prior_torque(cfg_model, cfg_limits, cfg_sup),
        ramp=cfg_sup.start_ramp * cfg_limits.torque_max * Ts,
        ramp_samples=samples_until(cfg_sup.reference_ramp_time, Ts) if controlled else 0,
        feed_forward=cfg_sup.start_feed_forward if controlled else 0.0,
    )


def road_prior_torque(cfg_model, cfg_limits, cfg_sup) -> float:
    """The motor torque that drives the rear axle at ``road_prior`` times its static load (N m),
    within the torque limit: what a start lets through at once before control has held the road."""
    b, length = cfg_model.cg_to_rear, cfg_model.wheelbase
    fz_rear = cfg_model.mass * GRAVITY * (length - b) / length
    t = cfg_sup.road_prior * fz_rear * cfg_model.wheel_radius / cfg_model.gear_ratio
    return min(t, cfg_limits.torque_max)


def request_direction(req: float, brake: float, p: SupervisorParams) -> float:
    """+1 traction, -1 braking (regenerative, or hydraulic while the motor request is neutral and
    counter torque is allowed), 0 neutral."""
    if req > p.deadband:
        return 1.0
    if req < -p.deadband or (brake > 0.0 and p.counter > 0.0):
        return -1.0
    return 0.0


def driver_torque(req: float, p: SupervisorParams) -> float:
    """The driver's request within the torque limits; 0 if it is not finite."""
    if not math.isfinite(req):
        return 0.0
    return p.torque_min if req < p.torque_min else (p.torque_max if req > p.torque_max else req)


def wants_activation(
    kl: float, kr: float, kappa_mag: float, d: float, vx: float, p: SupervisorParams,
    kl_prev: float, kr_prev: float,
) -> bool:
    """A rear slip exceeds the reference in the direction of the request (and vx >= v_min); with
    predictive activation the slip predicted ``lead`` samples ahead from its last change."""
    if d == 0.0 or vx < p.v_min:
        return False
    pl = kl + p.lead * (kl - kl_prev)
    pr = kr + p.lead * (kr - kr_prev)
    if p.lead > 0.0 and vx >= p.lead_v_min and (
        (d * pl > kappa_mag and d * kl > 0.5 * kappa_mag)
        or (d * pr > kappa_mag and d * kr > 0.5 * kappa_mag)
    ):  # predicted to cross, and at least half-way there (not a noise spike)
        return True
    return d * kl > kappa_mag or d * kr > kappa_mag


def motor_envelope_max(wl: float, wr: float, p: SupervisorParams) -> float:
    """The largest drive torque the motor delivers at the driven wheels' speeds (rad/s): the
    torque limit, or the power limit over the motor speed below it (N m)."""
    wm = p.gear * 0.5 * (wl + wr)
    awm = wm if wm >= 1.0 else (-wm if wm <= -1.0 else 1.0)
    if p.power_max > 0.0 and p.power_max < p.torque_max * awm:
        return p.power_max / awm
    return p.torque_max


def motor_envelope_min(wl: float, wr: float, p: SupervisorParams) -> float:
    """The most negative (regenerative) torque the motor delivers there (N m)."""
    wm = p.gear * 0.5 * (wl + wr)
    awm = wm if wm >= 1.0 else (-wm if wm <= -1.0 else 1.0)
    if p.regen_power_max > 0.0 and p.regen_power_max < -p.torque_min * awm:
        return -p.regen_power_max / awm
    return p.torque_min


def driver_command(
    state: SupervisorState, req: float, d: float, u_last: float, p: SupervisorParams
) -> float:
    """The driver's torque as slip control lets it through (N m, not yet within the stability
    layer's range). With ``road_start`` (``handover = "controlled"``) a request passes at once up
    to the torque the road carried when control last held direction ``d`` (the prior
    ``road_prior`` until it has), and beyond that it rises at ``start_ramp``: a full-torque step
    cannot reach the motor before control can see the slip it causes. Without, the request within
    the torque limits (the paper's rule)."""
    u = driver_torque(req, p)
    if not p.road_start or d == 0.0:
        return u
    mag = d * u
    if mag <= 0.0:
        return u
    road = state.road_drive if d > 0.0 else state.road_brake
    if road <= 0.0:
        road = p.road_prior
    last = d * u_last + p.ramp
    allowed = road if road > last else last
    return d * allowed if mag > allowed else u


def remember_road(state: SupervisorState, u: float, d: float, active: bool,
                  p: SupervisorParams) -> None:
    """The torque the road carries in direction ``d``: under control (once settled after its
    start) a first-order memory of the torque held; in the driver's hands it only rises, towards a
    larger torque carried without slip control (time constant ``road_memory_time``)."""
    if d == 0.0 or (active and state.n_active < p.road_settle):
        return
    mag = d * u if d * u > 0.0 else 0.0
    road = state.road_drive if d > 0.0 else state.road_brake
    if road <= 0.0:
        road = mag if active else 0.0
    elif active or mag > road:
        road += p.road_rate * (mag - road)
    if d > 0.0:
        state.road_drive = road
    else:
        state.road_brake = road


def clip(u: float, lo: float, hi: float) -> float:
    """``u`` within ``[lo, hi]``."""
    return lo if u < lo else (hi if u > hi else u)


def limit_torque(
    u: float, u_prev: float, d: float, p: SupervisorParams, lo: float, hi: float, brake: float
) -> float:
    """Rate limit, then the range of direction ``d`` within ``[lo, hi]`` (the torque limits,
    scaled by the stability layer): ``[0, hi]`` in traction, ``[lo, 0]`` in braking (the
    driver's side of zero), ``[lo, counter]`` under hydraulic braking (``brake > 0``), where up
    to ``counter`` N m of drive torque may turn locking rear wheels back up."""
    if u > u_prev + p.du_max:
        u = u_prev + p.du_max
    elif u < u_prev - p.du_max:
        u = u_prev - p.du_max
    if d > 0.0:
        lo = 0.0
    elif d < 0.0 and brake > 0.0:
        hi = p.counter
    else:
        hi = 0.0
    return lo if u < lo else (hi if u > hi else u)


def bad_input(state: SupervisorState, req: float, p: SupervisorParams) -> float:
    """Defined behaviour on a non-finite measurement: returns the torque (N m); ``state.active``
    tells whether control still holds it."""
    if state.fault_count < INT32_MAX:  # saturate: no overflow after 2^31 bad samples
        state.fault_count += 1
    state.have_prev = False
    if state.active and state.fault_count <= p.hold_samples:
        state.mode = MODE_HOLD
        return state.u_prev
    state.active = False
    state.mode = MODE_FAULT
    d = 1.0 if req > p.deadband else (-1.0 if req < -p.deadband else 0.0)
    u = driver_command(state, req, d, state.u_prev, p)
    state.u_prev = u
    return u
