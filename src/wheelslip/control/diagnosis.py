"""Sensor fault detection and diagnosis: cross-checks of the measurements against each other and
against what the car can do, a latched diagnostic code (``fault_code``) and a degraded mode per
fault (docs/faults.md has the table and the limits, measured).

Per sample (before the input plausibility, so a wheel it keeps rejecting is seen too; a sample
beyond the plausibility's ranges is not looked at), with ``z_i`` a wheel's speed moved to the
car's centre line (its radius under load and under a_y, -+ r t/2 with ``r`` the median of the
gyro's, the path's a_y / v and the front wheels' yaw rate) and ``v`` the speed estimate of the
last sample, checks that run above ``v_min``::

    sign      a wheel reads below -1 m/s while the car moves forwards          WHEEL_SIGN
    step      a wheel jumps by more than its torques can move it in a sample    WHEEL_STEP
              (wheel_accel_max Ts) and does not jump back within recover_time;
              or steps by step_min in one sample, alone on its axle, with the
              slope the same before and after it for recover_time (an offset)
    erratic   such jumps, or kinks (second differences beyond KINK_SHARE of    WHEEL_ERRATIC
              that), erratic_jumps times within ~erratic_time each; or the
              second difference's RMS over noise_time beyond noise_min and
              twice the axle partner's
    stuck     a wheel repeats its value exactly while its axle partner moves   WHEEL_STUCK
              and v moves by stuck_speed_change
    low       the lowest wheel below the next by ratio_tolerance v +           WHEEL_LOW
              speed_tolerance while nothing brakes it (front: no hydraulic
              brake; rear: no brake nor regen, each for free_time) and another
              is a wheel nothing drives (it cannot read high)
    apart     a front wheel away from the other and from the speed predicted   WHEEL_APART
              from a_x since they agreed (the other within half the tolerance)
    a_x       a two-state observer of v and the a_x offset b on the free front  AX
              wheels (bandwidth ax_bandwidth): |b| > ax_offset_max
    yaw       r against the front wheels' yaw rate (tolerance) and a_y / v      YAW
              (half of it, same side), lagged over check_time
    a_y       on a straight with r confirmed by the wheels and the rears alike: AY
              |a_y - r v| > ay_tolerance
    steering  the car turns, not sliding, r confirmed by the wheels, the rears  STEER
              alike, at a yaw rate a neutral car at the (lagged) steering does
              not reach by steering_margin; or it is steered steadily by more
              than steering_min and neither turns nor accelerates sideways
    torque    the rear wheels' torque from their acceleration, a_x less the     TORQUE
              observer's offset and the road loads against the command through
              the motor's lag, beyond torque_tolerance (+ shares of the command
              and its change) for torque_confirm_time; not while braked

Each check must hold for ``confirm_time`` (the step check: ``recover_time``), then its channel
bit and its kind bit are latched until :func:`reset` (the controller's ``reset()``): a
production ECU keeps its trouble codes. Degraded modes (applied by :mod:`.stack` only while a
bit is set, so without a fault every result is what it was):

* a wheel: replaced by its axle partner (speed from the remaining front wheel, slip from the
  remaining rear wheel);
* a_x: corrected by the offset estimated at detection, the ESC's estimate frozen;
* a_y: the ESC's estimate frozen and the stability layer's cap (``degraded_cap``);
* yaw rate, steering: the stability layer's cap;
* two sensors or more, or both wheels of an axle: ``FALLBACK``, the torque range ramps down to
  ``fallback_torque`` of the limits over ``fallback_time``; the motor's torque not the
  command's (``TORQUE``): the same ramp.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from .params import param
from .plausible import PlausibilityParams
from .speed import SpeedParams, front_radius, rear_radius
from .supervisor import INT32_MAX

GRAVITY = 9.81  #: m/s^2, the rolling resistance's weight

# --- the diagnostic code: every bit declared once (the C header's #defines, the docs table and
# --- the Python names all come from FAULTS) ------------------------------------------------
FAULT_WHEEL_FL = 1
FAULT_WHEEL_FR = 2
FAULT_WHEEL_RL = 4
FAULT_WHEEL_RR = 8
FAULT_AX = 16
FAULT_AY = 32
FAULT_YAW = 64
FAULT_STEER = 128
FAULT_WHEEL_SIGN = 256
FAULT_WHEEL_STEP = 512
FAULT_WHEEL_ERRATIC = 1024
FAULT_WHEEL_STUCK = 2048
FAULT_WHEEL_LOW = 4096
FAULT_FALLBACK = 8192
FAULT_WHEEL_APART = 16384
FAULT_TORQUE = 32768
#: The channel bits (one per sensor) and the ones that freeze the ESC or cap the torque.
FAULT_WHEELS = 15
FAULT_FRONTS = 3
FAULT_CHANNELS = 255
FAULT_FREEZE_ESC = 48  # AX | AY
FAULT_CAP = 224  # AY | YAW | STEER
FAULT_RAMP = 40960  # FALLBACK | TORQUE: the torque range ramps down

#: A wheel's second difference beyond this share of its step limit is a kink (the example cars'
#: largest in every manoeuvre, friction steps and noise 0.05 rad/s included: 2.8 rad/s, a tenth
#: of the default car's 28 rad/s limit).
KINK_SHARE = 0.3
#: A wheel's second difference's mean square beyond this many times its axle partner's is its own
#: (noise); a road's or the driveline's moves both wheels of an axle alike.
NOISE_RATIO = 4.0

_REPLACED = "its value is replaced by the {0} wheel's ({1} from the remaining {2} wheel)"


@dataclass(frozen=True)
class Fault:
    """One bit of ``fault_code``."""

    name: str  #: FAULT_<name> in Python, WHEELSLIP_FAULT_<name> in C
    value: int  #: the bit's value (a power of 2)
    meaning: str
    degraded: str  #: the degraded mode it starts ("" for a kind bit)


FAULTS: tuple[Fault, ...] = (
    Fault("WHEEL_FL", FAULT_WHEEL_FL, "front-left wheel-speed sensor failed",
          _REPLACED.format("front-right", "speed", "front")),
    Fault("WHEEL_FR", FAULT_WHEEL_FR, "front-right wheel-speed sensor failed",
          _REPLACED.format("front-left", "speed", "front")),
    Fault("WHEEL_RL", FAULT_WHEEL_RL, "rear-left wheel-speed sensor failed",
          _REPLACED.format("rear-right", "slip", "rear")),
    Fault("WHEEL_RR", FAULT_WHEEL_RR, "rear-right wheel-speed sensor failed",
          _REPLACED.format("rear-left", "slip", "rear")),
    Fault("AX", FAULT_AX, "longitudinal accelerometer: a_x disagrees with the derivative of the "
          "free-rolling front wheels (an offset)",
          "a_x corrected by the offset estimated at detection; the ESC's estimate frozen"),
    Fault("AY", FAULT_AY, "lateral accelerometer: a_y disagrees with yaw rate x speed on a "
          "straight", "the ESC's estimate frozen; the stability layer's torque cap"),
    Fault("YAW", FAULT_YAW, "yaw-rate sensor: disagrees with the front wheels' speed difference "
          "over the track and with a_y / v_x", "the stability layer's torque cap"),
    Fault("STEER", FAULT_STEER, "steering sensor: the car turns as the measured steering angle "
          "cannot make it, or is steered and does not turn", "the stability layer's torque cap"),
    Fault("WHEEL_SIGN", FAULT_WHEEL_SIGN, "kind: a wheel reads backwards while the car moves "
          "forwards", ""),
    Fault("WHEEL_STEP", FAULT_WHEEL_STEP, "kind: a wheel jumped by more than its torques can "
          "move it and did not come back (a drop to 0, a sign flip), or stepped in one sample "
          "with its acceleration the same before and after (an offset, a gain's onset)", ""),
    Fault("WHEEL_ERRATIC", FAULT_WHEEL_ERRATIC, "kind: repeated such jumps, or a second "
          "difference's RMS beyond noise_min and twice its axle partner's (a noise burst)", ""),
    Fault("WHEEL_STUCK", FAULT_WHEEL_STUCK, "kind: a wheel repeats its value exactly while the "
          "car's speed changes", ""),
    Fault("WHEEL_LOW", FAULT_WHEEL_LOW, "kind: a wheel that nothing brakes reads below the "
          "others, one of them a wheel that nothing drives (a gain, a tooth short, a 0)", ""),
    Fault("WHEEL_APART", FAULT_WHEEL_APART, "kind: a front wheel apart from the other and from "
          "the speed integrated from a_x since they agreed (a gain or a stick while the rears "
          "are braked or driven)", ""),
    Fault("FALLBACK", FAULT_FALLBACK, "two sensors or more failed, or both wheels of an axle",
          "torque-limited fallback: the torque range ramps down to fallback_torque of the "
          "limits over fallback_time"),
    Fault("TORQUE", FAULT_TORQUE, "actuator: the torque the wheels get (from a_x less the a_x "
          "observer's offset, the road loads and the rear wheels' acceleration) is not the "
          "command's through the motor's lag (lost, limited, offset)",
          "the FALLBACK ramp: the torque range ramps down to fallback_torque of the limits over "
          "fallback_time (slip control goes on within it)"),
)
#: name -> bit value, e.g. ``FAULT_CODES["WHEEL_RL"] == 4``.
FAULT_CODES = {f.name: f.value for f in FAULTS}


def fault_names(code: int) -> list[str]:
    """The names of the bits set in ``code``, in table order."""
    return [f.name for f in FAULTS if code & f.value]


def fault_table_markdown() -> str:
    """The docs' table of the bits (docs/faults.md holds it; a test keeps them equal)."""
    rows = ["| bit | value | name | meaning | degraded mode |", "|---|---|---|---|---|"]
    for f in FAULTS:
        rows.append(f"| {f.value.bit_length() - 1} | {f.value} | `{f.name}` | {f.meaning} | "
                    f"{f.degraded or '-'} |")
    return "\n".join(rows)


@dataclass(slots=True)
class DiagnosisParams:
    """Run-time parameters (compiled from DiagnosisConfig, the car and Ts)."""

    C_PREFIX: ClassVar[str] = "DIAG_"

    on: bool = param("1: run the checks and the degraded modes")
    Ts: float = param("sample time (s)")
    v_min: float = param("the checks run above this speed (m/s)")
    half_track_front: float = param("half the front track (m)")
    half_track_rear: float = param("half the rear track (m)")
    lt_front: float = param("load onto the outer front wheel per a_y (kg)")
    lt_rear: float = param("the same at the rear (kg)")
    wheelbase: float = param("wheelbase L (m)")
    step: float = param("largest wheel-speed step in a sample (rad/s)")
    away_samples: int = param("samples a jump may stay away")
    jump_count: float = param("jumps (leaky count) of an erratic wheel")
    jump_leak: float = param("the count's decay per sample")
    stuck_dv: float = param("speed change that shows a wheel stuck (m/s)")
    ratio_tol: float = param("a low wheel's tolerance, share of v (-)")
    speed_tol: float = param("its absolute part (m/s)")
    free_samples: int = param("samples after brake/drive to be free")
    ax_free_samples: int = param("samples after a brake: a_x check")
    free_torque: float = param("rear wheels free below this (N m)")
    confirm_samples: int = param("samples a check must fail")
    pred_samples: int = param("samples the a_x observer predicts alone")
    front_jump: float = param("front wheels' changes apart: a step (m/s)")
    l1: float = param("a_x observer: speed gain (-)")
    l2: float = param("a_x observer: offset gain (1/s)")
    ax_max: float = param("a_x offset tolerated (m/s^2)")
    lag: float = param("Ts / tau of the yaw and a_y residuals (-)")
    yaw_tol: float = param("yaw-rate residual tolerated (rad/s)")
    yaw_rel: float = param("plus this share of |yaw rate| (-)")
    ay_tol: float = param("|a_y - r v| tolerated on a straight (m/s^2)")
    straight_steer: float = param("|steering| of a straight (rad)")
    straight_yaw: float = param("|yaw rate| of a straight (rad/s)")
    steer_lag: float = param("Ts / tau of the steering's yaw rate (-)")
    steer_margin: float = param("yaw beyond a neutral car's (-)")
    yaw_turn: float = param("least |yaw rate| of the steering check (rad/s)")
    slide_tol: float = param("|a_y - r v| of a sliding car (m/s^2)")
    steer_min: float = param("steady steering that must turn the car (rad)")
    ay_small: float = param("'no turning': |a_y|, |r| v below (m/s^2)")
    cap: float = param("stability cap with a yaw, a_y or steering fault (-)")
    fallback: float = param("fallback share of the torque limits (-)")
    fallback_step: float = param("the fallback ramp's step (-)")
    step_min: float = param("one-sample step with the same slope around it (rad/s)")
    noise_ms: float = param("noise: mean square second difference (rad^2/s^2)")
    noise_flt: float = param("Ts / (Ts + noise_time) (-)")
    tq_lag: float = param("Ts / (Ts + the motor's lag and delay) (-)")
    tq_flt: float = param("Ts / (Ts + torque filter time) (-)")
    tq_gear: float = param("gear ratio motor to wheels (-)")
    tq_eta: float = param("driveline efficiency (-)")
    tq_inertia: float = param("a rear wheel's inertia with the driveline's (kg m^2)")
    tq_radius: float = param("rear wheel radius (m)")
    tq_mass: float = param("the car's mass (kg)")
    tq_drag: float = param("aerodynamic drag per (m/s)^2 (N s^2/m^2)")
    tq_roll: float = param("rolling resistance (N)")
    tq_abs: float = param("torque residual tolerated (N m at the wheels)")
    tq_rel: float = param("plus this share of the commanded torque (-)")
    tq_dyn: float = param("plus this many times its change per sample (-)")
    tq_confirm: int = param("samples the torque check must fail")


@dataclass(slots=True)
class DiagnosisState:
    """Memory of the checks and the latched code."""

    code: int = 0  #: the latched fault_code
    w: list[float] = field(default_factory=lambda: [0.0] * 4)  #: wheels used (rad/s)
    last: list[float] = field(default_factory=lambda: [0.0] * 4)  #: last raw wheels (rad/s)
    z: list[float] = field(default_factory=lambda: [0.0] * 4)  #: centre-line speeds (m/s)
    away: list[float] = field(default_factory=lambda: [0.0] * 4)  #: samples since a jump
    jumps: list[float] = field(default_factory=lambda: [0.0] * 4)  #: leaky count of jumps
    neg: list[float] = field(default_factory=lambda: [0.0] * 4)  #: samples reading backwards
    same: list[float] = field(default_factory=lambda: [0.0] * 4)  #: samples repeating exactly
    anchor: list[float] = field(default_factory=lambda: [0.0] * 4)  #: v when that began (m/s)
    low: list[float] = field(default_factory=lambda: [0.0] * 4)  #: samples reading low
    apart: list[float] = field(default_factory=lambda: [0.0, 0.0])  #: fronts: samples apart
    primed: bool = False  #: ``last`` holds a sample
    prev: list[float] = field(default_factory=lambda: [0.0] * 4)  #: the raw wheels before
    kinks: list[float] = field(default_factory=lambda: [0.0] * 4)  #: leaky count of kinks
    primed2: bool = False  #: ``prev`` holds a sample
    n_front_free: int = 0  #: samples without hydraulic brake
    n_rear_free: int = 0  #: samples without brake and regen
    n_rear_undriven: int = 0  #: samples without drive torque
    ax_on: bool = False  #: the a_x observer runs
    vh: float = 0.0  #: its speed (m/s)
    bh: float = 0.0  #: its a_x offset estimate (m/s^2)
    ax_bias: float = 0.0  #: the offset at detection, subtracted from a_x (m/s^2)
    n_pred: int = 0  #: samples the observer has predicted without the wheels
    was_quiet: bool = False  #: no front wheel was suspect in the last sample
    n_ax: int = 0
    e_w: float = 0.0  #: lagged yaw rate minus the front wheels' (rad/s)
    e_a: float = 0.0  #: lagged yaw rate minus a_y / v (rad/s)
    n_yaw: int = 0
    n_ay: int = 0
    r_st: float = 0.0  #: lagged yaw rate of the steering, neutral car (rad/s)
    n_steer: int = 0
    n_alike: int = 0  #: samples the rear wheels read alike
    fb: float = 1.0  #: torque share of the fallback ramp (-)
    prev2: list[float] = field(default_factory=lambda: [0.0] * 4)  #: the raw wheels before those
    primed3: bool = False  #: ``prev2`` holds a sample
    sev: list[float] = field(default_factory=lambda: [0.0] * 4)  #: samples since a one-sample step
    s_base: list[float] = field(default_factory=lambda: [0.0] * 4)  #: the wheel after it
    s_slope: list[float] = field(default_factory=lambda: [0.0] * 4)  #: the slope around it
    s_tol: list[float] = field(default_factory=lambda: [0.0] * 4)  #: half of it (rad/s)
    kv: list[float] = field(default_factory=lambda: [0.0] * 4)  #: mean square 2nd difference
    n_noise: list[float] = field(default_factory=lambda: [0.0] * 4)  #: samples of noise
    scnt: list[float] = field(default_factory=lambda: [0.0] * 4)  #: such steps since then
    tq_p: float = 0.0  #: the command through the motor's lag (N m)
    tq_tp: float = 0.0  #: its torque at the wheels, last sample (N m)
    tq_r: float = 0.0  #: filtered torque residual (N m)
    tq_a: float = 0.0  #: filtered |commanded wheel torque| (N m)
    tq_d: float = 0.0  #: filtered |its change per sample| (N m)
    n_tq: int = 0


def diagnosis_params(cfg, model, free_torque: float, Ts: float,
                     torque_max: float = 400.0) -> DiagnosisParams:
    """Compile DiagnosisParams from a DiagnosisConfig, the ModelConfig, the estimator's free
    torque (N m) and the motor's peak drive torque (N m)."""
    w = cfg.ax_bandwidth
    return DiagnosisParams(
        cfg.enabled, Ts, cfg.v_min, 0.5 * cfg.track_front, 0.5 * cfg.track_rear,
        cfg.load_per_ay_front, cfg.load_per_ay_rear,
        model.wheelbase, cfg.wheel_accel_max * Ts,
        max(1, int(round(cfg.recover_time / Ts))), float(cfg.erratic_jumps),
        Ts / cfg.erratic_time, cfg.stuck_speed_change, cfg.ratio_tolerance,
        cfg.speed_tolerance, int(round(cfg.free_time / Ts)), int(round(cfg.ax_free_time / Ts)),
        free_torque,
        max(1, int(round(cfg.confirm_time / Ts))), int(round(1.0 / Ts)), cfg.front_jump,
        2.0 * w * Ts,
        w * w * Ts,
        cfg.ax_offset_max, Ts / cfg.check_time, cfg.yaw_rate_tolerance,
        cfg.yaw_rate_relative, cfg.ay_tolerance, cfg.straight_steering, cfg.straight_yaw_rate,
        Ts / cfg.yaw_response_time, cfg.steering_margin, cfg.steering_yaw_rate_min,
        cfg.slide_tolerance, cfg.steering_min, cfg.ay_small, cfg.degraded_cap,
        cfg.fallback_torque, (1.0 - cfg.fallback_torque) * Ts / cfg.fallback_time,
        cfg.step_min, cfg.noise_min * cfg.noise_min, Ts / (Ts + cfg.noise_time),
        Ts / (Ts + model.actuator_time_constant + model.actuator_delay),
        Ts / (Ts + cfg.torque_filter_time), model.gear_ratio, cfg.efficiency,
        model.wheel_inertia, model.wheel_radius, model.mass, cfg.drag,
        cfg.rolling_resistance * model.mass * GRAVITY,
        cfg.torque_tolerance * torque_max * model.gear_ratio, cfg.torque_relative,
        cfg.torque_dynamic, max(1, int(round(cfg.torque_confirm_time / Ts))),
    )


def wheel_bit(k: int) -> int:
    """FAULT_WHEEL_FL, _FR, _RL, _RR for wheel index 0..3."""
    return FAULT_WHEEL_FL if k == 0 else (
        FAULT_WHEEL_FR if k == 1 else (FAULT_WHEEL_RL if k == 2 else FAULT_WHEEL_RR))


def _count(n: int, on: bool) -> int:
    """A consecutive-sample counter: +1 (saturating) while ``on``, else 0."""
    if not on:
        return 0
    return n + 1 if n < INT32_MAX else n


def _step_size(x0: float, x1: float, x2: float, x3: float) -> float:
    """A step between ``x1`` and ``x2`` of four samples with the slope the same before and
    after it (x1 - x0 and x3 - x2 within half the step, none of the three differences 0): the
    step less the slope around it; else 0."""
    d0 = x1 - x0
    d1 = x2 - x1
    d = x3 - x2
    sj = d1 - 0.5 * (d0 + d)
    if abs(d - d0) < 0.5 * abs(sj) and d0 != 0.0 and d1 != 0.0 and d != 0.0:
        return sj
    return 0.0


def diagnose(
    st: DiagnosisState, w: list[float], ax: float, ay: float, brake: float, yaw: float,
    steer: float, v: float, u_prev: float, p: DiagnosisParams, ps: SpeedParams,
    pp: PlausibilityParams,
) -> int:
    """One sample of the checks (finite inputs): updates ``st.code`` (latched bits), writes the
    wheel speeds the controller is to use into ``st.w`` (``w`` unless a wheel is latched) and
    returns the code. ``v``: the speed estimate of the last sample (m/s); ``u_prev``: the motor
    torque of the last sample (N m). A sample beyond the plausibility's ranges (``pp``), which
    takes the bad-input path anyway, is not looked at (its magnitudes could overflow a float)."""
    ok = True
    for k in range(4):
        wk = w[k]
        st.w[k] = wk
        if not -pp.wheel_speed_max <= wk <= pp.wheel_speed_max:
            ok = False
    if not p.on:
        return 0
    if not (ok and -pp.accel_max <= ax <= pp.accel_max and -pp.accel_max <= ay <= pp.accel_max
            and -pp.yaw_rate_max <= yaw <= pp.yaw_rate_max
            and -pp.steering_max <= steer <= pp.steering_max):
        return st.code
    z = st.z  # the state's arrays, by their short names (aliases, not copies)
    last = st.last
    away = st.away
    jumps = st.jumps
    same = st.same
    prev = st.prev
    kinks = st.kinks
    code = st.code
    moving = v > p.v_min
    st.n_front_free = _count(st.n_front_free, brake <= 0.0)
    st.n_rear_free = _count(st.n_rear_free, brake <= 0.0 and u_prev >= -p.free_torque)
    st.n_rear_undriven = _count(st.n_rear_undriven, u_prev <= p.free_torque)
    front_free = st.n_front_free >= p.free_samples
    rear_free = st.n_rear_free >= p.free_samples
    rear_undriven = st.n_rear_undriven >= p.free_samples
    r_f = front_radius(ax, v, ps)
    r_r = rear_radius(ax, v, ps)
    # a_y > 0 (left) loads the right wheels: their radius changes by load x a_y as the load
    # model's does (the left ones the other way)
    cf = ps.load_front * p.lt_front * ay
    cr = ps.load_rear * p.lt_rear * ay
    vl = r_f * (1.0 - cf) * w[0]
    vr = r_f * (1.0 + cf) * w[1]
    # the yaw rate the wheels are moved to the centre line with: the median of the gyro's, the
    # path's (a_y / v) and the front wheels' (v_FR - v_FL) / t_f, so that no one failed sensor
    # (nor a slide, where the path's differs) moves them apart
    ra = yaw
    rb = ay / v if moving else yaw
    rc = (vr - vl) / (2.0 * p.half_track_front)
    lo = ra if ra < rb else rb
    hi = rb if ra < rb else ra
    rm = hi if rc > hi else (lo if rc < lo else rc)
    hf = p.half_track_front * rm
    hr = p.half_track_rear * rm
    z0 = vl + hf
    z1 = vr - hf
    # the front wheels' changes in this sample apart by more than front_jump: one stepped
    jump_f = abs((z0 - z[0]) - (z1 - z[1])) > p.front_jump and st.primed
    z[0] = z0
    z[1] = z1
    z[2] = r_r * (1.0 - cr) * w[2] + hr
    z[3] = r_r * (1.0 + cr) * w[3] - hr
    w_sum_last = last[2] + last[3]  # the rear wheels of the last sample (the torque check)
    tq_primed = st.primed
    # each axle's wheels' difference through the one-sample step pattern (below): a step of one
    # wheel is one of the difference; the driveline's and the road's moves are both wheels'
    s_front = 0.0
    s_rear = 0.0
    if st.primed3:
        s_front = _step_size(st.prev2[0] - st.prev2[1], prev[0] - prev[1], last[0] - last[1],
                             w[0] - w[1])
        s_rear = _step_size(st.prev2[2] - st.prev2[3], prev[2] - prev[3], last[2] - last[3],
                            w[2] - w[3])
    # --- each wheel against itself and the car's direction
    for k in range(4):
        bit = wheel_bit(k)
        x = w[k]
        if (code & bit) == 0 and st.primed:
            d = x - last[k]
            if d > p.step or d < -p.step:  # no torque moves a wheel so far in one sample
                jumps[k] += 1.0
                away[k] = 0.0 if away[k] > 0.0 else 1.0  # away, or back again
            elif away[k] > 0.0:
                away[k] += 1.0
            if jumps[k] > 0.0:
                jumps[k] -= p.jump_leak
                if jumps[k] < 0.0:
                    jumps[k] = 0.0
            # a real wheel's acceleration changes smoothly (torques and tire forces through
            # lags; a friction step is one kink): kinks over KINK_SHARE of the step limit,
            # repeated, are noise
            kink = x - 2.0 * last[k] + prev[k]
            if st.primed2 and abs(kink) > KINK_SHARE * p.step and not (d > p.step
                                                                       or d < -p.step):
                kinks[k] += 1.0
            elif kinks[k] > 0.0:
                kinks[k] -= p.jump_leak
                if kinks[k] < 0.0:
                    kinks[k] = 0.0
            # a step in one sample (the one before this) with the slope the same before and
            # after it: a wheel's speed cannot jump (no impulse turns it), its acceleration can
            # (a friction step: the slope changes and stays), a held sample repeats exactly (a
            # dropout: the slope is 0 before the catch-up), a spike comes back (the slopes
            # around it are opposite)
            # (and the same step in its difference to its axle partner: the partner did not
            # step with it)
            if st.primed3:
                sj = _step_size(st.prev2[k], prev[k], last[k], x)
                sp = s_front if k < 2 else s_rear
                if k == 1 or k == 3:
                    sp = -sp
                if st.sev[k] > 1.0:  # after one: the wheel goes on along the slope it had
                    e = x - (st.s_base[k] + (st.sev[k] - 1.0) * st.s_slope[k])
                    if e > st.s_tol[k] or e < -st.s_tol[k]:  # it did not (a tire's grab)
                        st.sev[k] = 0.0
                        st.scnt[k] -= 1.0
                if moving and (sj > p.step_min or sj < -p.step_min) and abs(
                        sp - sj) < 0.5 * abs(sj):
                    st.scnt[k] += 1.0
                    if st.sev[k] == 0.0:
                        st.sev[k] = 1.0
                        st.s_base[k] = x
                        st.s_slope[k] = 0.5 * (prev[k] - st.prev2[k] + d)
                        st.s_tol[k] = 0.5 * abs(sj)
                if st.sev[k] > 0.0:
                    st.sev[k] += 1.0
                # noise: the mean square of the second difference over noise_time, beyond
                # noise_min^2 and NOISE_RATIO times its axle partner's (a rough road, a spin-up
                # moves both wheels of an axle)
                st.kv[k] += p.noise_flt * (kink * kink - st.kv[k])
            if jumps[k] >= p.jump_count or kinks[k] >= p.jump_count:
                code = code | bit | FAULT_WHEEL_ERRATIC
            elif away[k] > p.away_samples:  # one jump, or more than a spike's two
                code = code | bit | (FAULT_WHEEL_STEP if jumps[k] < 2.0
                                     else FAULT_WHEEL_ERRATIC)
            elif st.sev[k] > p.away_samples:  # one such step (an offset), or more (noise)
                code = code | bit | (FAULT_WHEEL_STEP if st.scnt[k] < 2.0
                                     else FAULT_WHEEL_ERRATIC)
            zk = z[k]
            if moving and zk < -1.0:  # backwards while the car goes forwards
                st.neg[k] += 1.0
                if st.neg[k] >= p.confirm_samples:
                    code = code | bit | FAULT_WHEEL_SIGN
            else:
                st.neg[k] = 0.0
            # exactly the last value while its axle partner moves (a whole bus held, e.g. lost
            # frames, repeats every wheel: not one sensor's fault)
            if x == last[k] and abs(zk) > 1.0 and same[k + 1 if k == 0 or k == 2
                                                            else k - 1] == 0.0:
                if same[k] == 0.0:
                    st.anchor[k] = v
                same[k] += 1.0
                dv = v - st.anchor[k]
                if same[k] >= p.confirm_samples and (dv > p.stuck_dv or dv < -p.stuck_dv):
                    code = code | bit | FAULT_WHEEL_STUCK
            else:
                same[k] = 0.0
        st.prev2[k] = prev[k]
        prev[k] = last[k]
        last[k] = x
    if st.primed3 and moving:
        for k in range(4):
            j = k + 1 if k == 0 or k == 2 else k - 1
            # (only against a partner still trusted: a failed one, stuck or replaced, has no
            # roughness to compare with, and a wheel spinning up at a friction drop would look
            # noisy beside it)
            if (code & wheel_bit(k)) == 0 and (code & wheel_bit(j)) == 0 and (
                    st.kv[k] > p.noise_ms and st.kv[k] > NOISE_RATIO * st.kv[j]):
                st.n_noise[k] += 1.0
                if st.n_noise[k] >= p.confirm_samples:
                    code = code | wheel_bit(k) | FAULT_WHEEL_ERRATIC
            else:
                st.n_noise[k] = 0.0
    st.primed3 = st.primed2
    st.primed2 = st.primed
    st.primed = True
    # --- each wheel against the others: a wheel nothing brakes reads at least the car's speed,
    # a wheel nothing drives at most (both up to the tolerance); so the lowest wheel, if below
    # all others by the tolerance while nothing brakes it and one of them is undriven, is wrong
    # (a steered front wheel reads v cos(delta): 1 - cos(delta) ~ delta^2 / 2 more)
    tol = (p.ratio_tol + 0.5 * steer * steer) * v + p.speed_tol
    k_min = -1
    z_min = 0.0
    z_next = 0.0
    n_front = 0
    n_rear = 0
    for j in range(4):  # the lowest healthy wheel and the next one above it
        if (code & wheel_bit(j)) == 0:
            zj = z[j]
            if n_front + n_rear == 0:
                z_min = zj
                k_min = j
            elif zj < z_min:
                z_next = z_min
                z_min = zj
                k_min = j
            elif n_front + n_rear == 1 or zj < z_next:
                z_next = zj
            if j < 2:
                n_front += 1
            else:
                n_rear += 1
    for k in range(4):
        if k == k_min and n_front + n_rear >= 2 and moving and (
                front_free if k < 2 else rear_free) and z_min < z_next - tol:
            # another wheel that nothing drives: a front one, or a rear one with no drive torque
            undriven = (n_front - (1 if k < 2 else 0)) > 0 or (
                rear_undriven and (n_rear - (1 if k >= 2 else 0)) > 0)
            if undriven:
                st.low[k] += 1.0
                if st.low[k] >= p.confirm_samples:
                    code = code | wheel_bit(k) | FAULT_WHEEL_LOW
            else:
                st.low[k] = 0.0
        else:
            st.low[k] = 0.0
    fronts_ok = (code & FAULT_WHEEL_FL) == 0 and (code & FAULT_WHEEL_FR) == 0
    # the rear wheels alike for free_time: no split-friction yaw moment (their slips differ
    # when the road does), which turns the car unsteered and pushes it sideways
    st.n_alike = _count(st.n_alike, abs(z[2] - z[3]) <= tol)
    alike = st.n_alike >= p.free_samples
    # the other checks take the front wheels as the truth: not while one of them is suspect (a
    # wheel check counting, or the two apart by the tolerance)
    quiet = True
    for k in range(2):
        if (code & wheel_bit(k)) == 0 and (st.low[k] > 0.0 or st.neg[k] > 0.0
                                           or away[k] > 0.0 or jumps[k] > 0.0
                                           or same[k] > 1.0 or st.sev[k] > 0.0):
            quiet = False
    if fronts_ok and (abs(z[0] - z[1]) > tol or jump_f):
        quiet = False
    if quiet and not st.was_quiet:
        st.ax_on = False  # the observer starts again from the wheels as they are now
    st.was_quiet = quiet
    # --- a_x against the free front wheels: an observer of the speed and the a_x offset
    if (code & FAULT_FRONTS) != (st.code & FAULT_FRONTS):
        st.ax_on = False  # the front wheels it runs on changed: start again
    if not quiet:
        # a front wheel suspect: the observer predicts from a_x alone (for up to pred_samples),
        # and a front wheel that leaves both the other one and that prediction has failed
        st.n_ax = 0
        if st.ax_on and st.n_pred < p.pred_samples:
            st.n_pred += 1
            st.vh += p.Ts * (ax - st.bh)
            if fronts_ok and moving and front_free:
                for k in range(2):
                    dk = abs(z[k] - st.vh)
                    d_other = abs(z[1 - k] - st.vh)
                    if dk > tol and d_other < 0.5 * tol:
                        st.apart[k] += 1.0
                        if st.apart[k] >= p.confirm_samples:
                            code = code | wheel_bit(k) | FAULT_WHEEL_APART
                    else:
                        st.apart[k] = 0.0
        else:
            st.ax_on = False
    elif moving and st.n_front_free >= p.ax_free_samples and (code & FAULT_AX) == 0 and (
            (code & FAULT_WHEEL_FL) == 0 or (code & FAULT_WHEEL_FR) == 0):
        if (code & FAULT_WHEEL_FL) != 0:
            zf = z[1]
        elif (code & FAULT_WHEEL_FR) != 0:
            zf = z[0]
        else:
            zf = 0.5 * (z[0] + z[1])
        if not st.ax_on:
            st.vh = zf
            st.bh = 0.0
            st.ax_on = True
        st.n_pred = 0
        st.apart[0] = 0.0
        st.apart[1] = 0.0
        e = zf - st.vh
        st.vh += p.Ts * (ax - st.bh) + p.l1 * e
        st.bh -= p.l2 * e
        st.n_ax = _count(st.n_ax, st.bh > p.ax_max or st.bh < -p.ax_max)
        if st.n_ax >= p.confirm_samples:
            code = code | FAULT_AX
            st.ax_bias = st.bh
    else:
        st.ax_on = False
        st.n_ax = 0
    # --- the actuator: the torque the rear wheels get (their acceleration, and a_x with the
    # road loads for the force the tires put down) against the command through the motor's lag
    # and delay; on both rear wheels together, which no differential's torque moves apart. Not
    # while a brake acts (its torque is not known), a rear wheel or a_x is suspect, or the a_x
    # observer is not running with its offset small (an a_x offset is its fault, not the motor's)
    st.tq_p += p.tq_lag * (u_prev - st.tq_p)
    tp = p.tq_gear * (st.tq_p * p.tq_eta if st.tq_p > 0.0 else st.tq_p / p.tq_eta)
    rear_quiet = True
    for k in range(2, 4):
        if st.low[k] > 0.0 or st.neg[k] > 0.0 or away[k] > 0.0 or jumps[k] > 0.0 or (
                kinks[k] > 0.0 or same[k] > 1.0 or st.sev[k] > 0.0):
            rear_quiet = False
    if ((code & FAULT_TORQUE) == 0 and tq_primed and moving and quiet and rear_quiet
            and st.ax_on and -0.5 * p.ax_max < st.bh < 0.5 * p.ax_max
            and (code & FAULT_AX) == 0 and (code & FAULT_WHEEL_RL) == 0
            and (code & FAULT_WHEEL_RR) == 0):
        wdot = (w[2] + w[3] - w_sum_last) / p.Ts
        fx = p.tq_mass * (ax - st.bh) + p.tq_drag * v * v + p.tq_roll
        res = p.tq_inertia * wdot + p.tq_radius * fx - tp
        st.tq_r += p.tq_flt * (res - st.tq_r)
        st.tq_a += p.tq_flt * (abs(tp) - st.tq_a)
        st.tq_d += p.tq_flt * (abs(tp - st.tq_tp) - st.tq_d)
        lim = p.tq_abs + p.tq_rel * st.tq_a + p.tq_dyn * st.tq_d
        st.n_tq = _count(st.n_tq, st.tq_r > lim or st.tq_r < -lim)
        if st.n_tq >= p.tq_confirm:
            code = code | FAULT_TORQUE
    else:
        st.tq_r = 0.0
        st.tq_a = abs(tp)
        st.tq_d = 0.0
        st.n_tq = 0
    st.tq_tp = tp
    # --- yaw rate against the front wheels and a_y; a_y on a straight; the steering
    ar = abs(yaw)
    if not quiet:
        confirmed = False
    elif moving and front_free and fronts_ok:
        rw = rc  # the front wheels' yaw rate
        st.e_w += p.lag * ((yaw - rw) - st.e_w)
        st.e_a += p.lag * ((yaw - ay / v) - st.e_a)
        lim = p.yaw_tol + p.yaw_rel * ar
        bad_w = st.e_w > lim or st.e_w < -lim
        # the path's yaw rate lags the body's at turn-in (the sideslip builds up): half the
        # tolerance, on the wheels' side
        bad_a = (st.e_a > 0.5 * lim and st.e_w > 0.0) or (st.e_a < -0.5 * lim and st.e_w < 0.0)
        if (code & FAULT_YAW) == 0:
            st.n_yaw = _count(st.n_yaw, bad_w and bad_a)
            if st.n_yaw >= p.confirm_samples:
                code = code | FAULT_YAW
        ea = v * st.e_a
        straight = (-p.straight_steer <= steer <= p.straight_steer
                    and -p.straight_yaw <= yaw <= p.straight_yaw)
        if (code & FAULT_AY) == 0 and (code & FAULT_YAW) == 0:
            st.n_ay = _count(st.n_ay, straight and alike and not bad_w
                             and (ea > p.ay_tol or ea < -p.ay_tol))
            if st.n_ay >= p.confirm_samples:
                code = code | FAULT_AY
        confirmed = not bad_w
    else:
        st.e_w = 0.0
        st.e_a = 0.0
        st.n_yaw = 0
        st.n_ay = 0
        confirmed = False
    if moving and (code & FAULT_STEER) == 0 and (code & FAULT_YAW) == 0 and (
            code & FAULT_AY) == 0:
        r_st = v * steer / p.wheelbase  # the yaw rate of a neutral car at this steering
        st.r_st += p.steer_lag * (r_st - st.r_st)
        m = r_st if r_st > st.r_st else st.r_st
        if yaw < 0.0:
            m = -r_st if -r_st > -st.r_st else -st.r_st
        slip = ay - yaw * v
        slide = slip > p.slide_tol or slip < -p.slide_tol
        # turning faster than the steering can make a car that does not oversteer, not sliding
        s1 = (confirmed and alike and not slide and ar > p.yaw_turn
              and m < (1.0 - p.steer_margin) * ar)
        # steered steadily, and neither turning nor accelerating sideways
        steady = abs(r_st - st.r_st) <= 0.1 * p.steer_margin * abs(st.r_st)
        s2 = (alike and abs(steer) > p.steer_min and steady and abs(ay) < p.ay_small
              and ar * v < p.ay_small)
        st.n_steer = _count(st.n_steer, s1 or s2)
        if st.n_steer >= p.confirm_samples:
            code = code | FAULT_STEER
    elif not moving:
        st.r_st = 0.0
        st.n_steer = 0
    # --- two sensors or more (or an axle's both wheels): the torque-limited fallback
    n = 0
    for k in range(8):
        bit = FAULT_WHEEL_FL if k == 0 else (FAULT_WHEEL_FR if k == 1 else (
            FAULT_WHEEL_RL if k == 2 else (FAULT_WHEEL_RR if k == 3 else (
                FAULT_AX if k == 4 else (FAULT_AY if k == 5 else (
                    FAULT_YAW if k == 6 else FAULT_STEER))))))
        if (code & bit) != 0:
            n += 1
    if n >= 2:
        code = code | FAULT_FALLBACK
    if (code & FAULT_RAMP) != 0 and st.fb > p.fallback:
        st.fb -= p.fallback_step
        if st.fb < p.fallback:
            st.fb = p.fallback
    st.code = code
    # --- the degraded wheels: a failed wheel's axle partner stands in for it
    if (code & FAULT_WHEELS) != 0:
        if (code & FAULT_WHEEL_FL) != 0:
            st.w[0] = w[1] if (code & FAULT_WHEEL_FR) == 0 else r_r * w[2] / r_f
        if (code & FAULT_WHEEL_FR) != 0:
            st.w[1] = w[0] if (code & FAULT_WHEEL_FL) == 0 else r_r * w[3] / r_f
        if (code & FAULT_WHEEL_RL) != 0:
            st.w[2] = w[3] if (code & FAULT_WHEEL_RR) == 0 else r_f * st.w[0] / r_r
        if (code & FAULT_WHEEL_RR) != 0:
            st.w[3] = w[2] if (code & FAULT_WHEEL_RL) == 0 else r_f * st.w[1] / r_r
    return code
