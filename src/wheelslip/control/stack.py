"""The slip-control stack ``supervisor -> estimator (ESC | SMC | fixed) -> lateral map ->
tracking controller (MPC | PID)`` and the factory :func:`make_controller`.

Names: ``mpc-esc`` (the paper's scheme), ``mpc`` (fixed slip reference), ``pid-smc`` (the paper's
baseline [will1998sliding]), ``pid`` (fixed reference), ``none`` (driver's request passed through,
within the torque limits).

:func:`stack_update` is the pure step ``(state, measurement, params) -> (state, command)``; the
state is a tree of slot dataclasses updated in place (as the exported C does with its struct) and
returned. Its scalar core :func:`stack_step` and the block functions it calls are the one source
of the controller's maths: the exported C is translated from them (:mod:`wheelslip.codegen.
translate`), so they stay in that subset (scalar float code, no tuples, no loops but
``range``). :class:`SlipControlStack` is the thin class shell with ``reset()`` / ``step()``; setting
``controller.config`` (or :meth:`~SlipControlStack.set_lateral_map`) recompiles the run-time
parameters before the next step, recomputing the MPC gain only when P, Q, R, N or the model change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any

from ..errors import ConfigError, ControllerError
from ..signals import Command, Measurement
from ..slip import V_EPS, paper_slip_scalar, slip_velocity_reference_scalar
from .config import ControllerConfig, controller_config, update_config
from .diagnosis import (
    FAULT_AX,
    FAULT_CAP,
    FAULT_FREEZE_ESC,
    FAULT_RAMP,
    DiagnosisParams,
    DiagnosisState,
    diagnose,
    diagnosis_params,
)
from .esc import ESCParams, ESCState, esc_params, esc_update
from .lateral import check_lateral, lateral_scale
from .mpc import MPCParams, MPCState, mpc_actuator, mpc_params, mpc_ramp_preview, mpc_update
from .params import from_config, param
from .pid import PIDParams, PIDState, pid_integrate, pid_output, pid_params, pid_start
from .plausible import PlausibilityParams, PlausibilityState, plausibility_params, plausible
from .sliding_mode import SMCParams, SMCState, smc_params, smc_reset, smc_update
from .speed import SpeedParams, SpeedState, front_radius, rear_radius, speed_params, speed_update
from .stability import StabilityParams, StabilityState, stability_params, stability_update
from .state import reset_slots
from .supervisor import (
    INT32_MAX,
    MODE_ACTIVE,
    MODE_DRIVER,
    MODE_NAMES,
    SupervisorParams,
    SupervisorState,
    bad_input,
    clip,
    driver_command,
    driver_torque,
    limit_torque,
    motor_envelope_max,
    motor_envelope_min,
    remember_road,
    request_direction,
    supervisor_params,
    wants_activation,
)

EST_FIXED, EST_ESC, EST_SMC = 0, 1, 2
CONTROLLER_NAMES = ("mpc-esc", "mpc", "pid-smc", "pid", "none")
_LAYOUT = {
    "mpc-esc": (True, EST_ESC),
    "mpc": (True, EST_FIXED),
    "pid-smc": (False, EST_SMC),
    "pid": (False, EST_FIXED),
}


@dataclass(slots=True)
class StackParams:
    """Run-time parameters of the whole stack: one block's per field, and the lateral map's and
    the fixed reference (plain floats; :mod:`.params`)."""

    sup: SupervisorParams
    mpc: MPCParams | None
    pid: PIDParams
    esc: ESCParams
    smc: SMCParams
    stab: StabilityParams
    speed: SpeedParams
    plaus: PlausibilityParams
    diag: DiagnosisParams
    use_mpc: bool = param("the tracking controller is the MPC (else the PID)", c=None)
    estimator: int = param("EST_FIXED, EST_ESC or EST_SMC", c=None)
    a_kappa: float = param("lateral map: reduction starts (m/s^2)", cfg="lateral.a_kappa")
    a_0: float = param("lateral map: reference reaches 0 (m/s^2)", cfg="lateral.a_0")
    kappa_fixed: float = param("slip reference magnitude (-)", cfg="supervisor.kappa_fixed")


@dataclass(slots=True)
class StackState:
    """All memory of the stack: one sub-state per block (the C struct's field prefixes), field
    defaults being the reset values (:mod:`.state`)."""

    sup: SupervisorState = field(default_factory=SupervisorState)
    mpc: MPCState = field(default_factory=MPCState)
    pid: PIDState = field(default_factory=PIDState)
    esc: ESCState = field(default_factory=ESCState)
    smc: SMCState = field(default_factory=SMCState)
    stab: StabilityState = field(default_factory=StabilityState)
    speed: SpeedState = field(default_factory=SpeedState)
    plaus: PlausibilityState = field(default_factory=PlausibilityState)
    diag: DiagnosisState = field(default_factory=DiagnosisState)
    vx: float = 0.0  #: vehicle speed used in the last sample (m/s)
    kappa_est: float = 0.0  #: mean rear slip, paper definition, signed (-)
    kappa_ref: float = 0.0  #: signed slip reference of the last step (-)


def compile_params(cfg: ControllerConfig, name: str) -> StackParams:
    """Run-time parameters for controller ``name`` from a validated configuration."""
    use_mpc, est = _LAYOUT[name]
    Ts = cfg.model.Ts
    return from_config(
        StackParams, dict(cfg),
        use_mpc=use_mpc,
        estimator=est,
        sup=supervisor_params(cfg.model, cfg.limits, cfg.supervisor),
        mpc=mpc_params(cfg.model, cfg.mpc) if use_mpc else None,
        pid=pid_params(cfg.pid, Ts),
        esc=esc_params(cfg.esc, Ts),
        smc=smc_params(cfg.smc, Ts),
        stab=stability_params(cfg.stability, cfg.model, Ts),
        speed=speed_params(cfg.estimator, cfg.model, Ts),
        plaus=plausibility_params(cfg.plausibility, cfg.model.wheel_radius, Ts),
        diag=diagnosis_params(cfg.diagnosis, cfg.model, cfg.estimator.free_torque, Ts,
                              cfg.limits.torque_max),
    )


@dataclass(frozen=True, eq=False)
class ControllerParams:
    """One controller resolved for a configuration: what the Python stack and the C library
    (:mod:`wheelslip.codegen`) take, compiled once (:func:`controller_params`).

    ``params`` is the stack's :class:`StackParams`, or for ``none`` the pass-through's
    :class:`~.supervisor.SupervisorParams`; ``config`` is the configuration they were compiled
    from (the export's manifest and hash record it). Two are equal only if they are one object
    (a cache of what was computed from them keys on it)."""

    name: str
    config: ControllerConfig
    params: StackParams | SupervisorParams


def controller_params(name: str, cfg: ControllerConfig) -> ControllerParams:
    """Controller ``name`` (``mpc-esc``, ``mpc``, ``pid-smc``, ``pid``, ``none``) compiled for
    the validated configuration ``cfg``."""
    if name == "none":
        return ControllerParams(name, cfg, supervisor_params(cfg.model, cfg.limits, cfg.supervisor))
    if name not in _LAYOUT:
        raise ControllerError(f"controller name: expected one of {CONTROLLER_NAMES}, got {name!r}")
    return ControllerParams(name, cfg, compile_params(cfg, name))


def reset_state(state: StackState, p: StackParams) -> None:
    """Every field of every block to its reset value (the C ``wheelslip_ctrl_reset`` is
    generated from the same fields)."""
    reset_slots(state)
    for f in fields(state):
        sub = getattr(state, f.name)
        if is_dataclass(sub):
            reset_slots(sub, getattr(p, f.name))


def stack_update(state: StackState, m: Measurement, p: StackParams) -> tuple[StackState, Command]:
    """One controller sample (Ts): see the module and :mod:`.supervisor` docstrings."""
    return state, stack_command(state, m, p)


def stack_command(state: StackState, m: Measurement, p: StackParams) -> Command:
    """:func:`stack_update`'s command alone (what :meth:`SlipControlStack.step` returns: one call
    and one tuple fewer per sample)."""
    w = m.wheel_speed
    try:
        wheels = w.tolist()  # an ndarray, the usual case (no test on the hot path)
    except AttributeError:  # any other sequence
        wheels = [float(x) for x in w]
    u = stack_step(state, wheels, m.vx_est, m.ax, m.ay, m.torque_request, m.brake_pedal,
                   m.yaw_rate, m.steering, m.ground_speed, p)
    return Command(u, state.sup.active, state.kappa_ref)


def stack_step(
    state: StackState, w: list[float], vx: float, ax: float, ay: float, req: float,
    brake: float, yaw: float, steer: float, vg: float, p: StackParams,
) -> float:
    """One controller sample: returns the motor torque (N m); ``state.sup.active`` and
    ``state.kappa_ref`` hold the rest of the command. ``w``: wheel speeds FL, FR, RL, RR
    (rad/s); ``vg``: the ground-speed sensor (m/s), read only by the speed estimator and only
    if the car has one (not finite: no reading this sample, not a fault). Scalar float code:
    the exported C is translated from it (:mod:`wheelslip.codegen`)."""
    sup = state.sup
    sp = p.sup
    # one test for every field read: a sum is not finite if any term is not (or if finite
    # terms overflow, which no plausible measurement does)
    if not math.isfinite(w[0] + w[1] + w[2] + w[3] + vx + ax + ay + req + brake + yaw + steer):
        return bad_input(sup, req, sp)
    # sensor faults (before the plausibility, which would reject a failed wheel's samples):
    # the code latches, and wv is w with a failed wheel replaced by its axle partner
    code = diagnose(state.diag, w, ax, ay, brake, yaw, steer, state.vx, sup.u_prev, p.diag,
                    p.speed, p.plaus)
    wv = state.diag.w
    wl = wv[2]
    wr = wv[3]
    if not plausible(state.plaus, wv, vx, ax, ay, brake, yaw, steer, p.plaus):
        return bad_input(sup, req, sp)  # finite, but no car's: as if it were not finite
    if (code & FAULT_AX) != 0:  # a_x less the offset estimated at detection
        ax = ax - state.diag.ax_bias
    sup.fault_count = 0
    u_last = sup.u_prev  # the torque commanded last sample (the bumpless start rewrites u_prev)
    # w: the four wheel speeds as a list (an array in the C), typed as a 4-tuple in speed_update
    r_rear = rear_radius(ax, vx, p.speed)  # the radii under this sample's load
    r_front = front_radius(ax, vx, p.speed)
    vx = speed_update(state.speed, wv, ax, sup.u_prev, brake, vx, r_front, r_rear,  # type: ignore[arg-type]
                      vg, p.speed)
    state.vx = vx
    if not sup.have_prev:
        state.mpc.wl_prev = wl
        state.mpc.wr_prev = wr
        state.mpc.vx_prev = vx
        sup.have_prev = True
    # the rear wheels' slips
    kl = paper_slip_scalar(wl, vx, r_rear)
    kr = paper_slip_scalar(wr, vx, r_rear)
    kmean = 0.5 * (kl + kr)
    state.kappa_est = kmean
    # --- stability layer: the torque range this sample, whoever commands the torque
    scale = stability_update(state.stab, vx, ay, yaw, steer, kl, kr, p.stab)
    if code != 0:  # degraded: a yaw-rate, a_y or steering fault caps, the fallback ramps
        if (code & FAULT_CAP) != 0 and scale > p.diag.cap:
            scale = p.diag.cap
        if (code & FAULT_RAMP) != 0:  # the fallback, or the motor's torque is not the command's
            scale = scale * state.diag.fb
    lo = scale * motor_envelope_min(wl, wr, sp)  # what the motor delivers at this speed
    hi = scale * motor_envelope_max(wl, wr, sp)
    d = request_direction(req, brake, sp)
    u_drv = driver_command(sup, req, d, u_last, sp)  # the request as slip control lets it pass
    active = sup.active
    flipped = False
    if active and (d != sup.direction or vx < sp.v_min):
        # a flip to the other direction keeps control (no torque step through the hand-back)
        flipped = sp.keep_flip and d != 0.0 and vx >= sp.v_min
        active = False
    dd = sup.direction if active else d
    if dd == 0.0:
        dd = 1.0
    # --- slip reference magnitude from the estimator, then the lateral map
    if p.estimator == EST_ESC:
        # the delay counted in samples: decides as t_active >= esc_delay (see samples_until)
        enable = (
            state.esc.on and active and sup.n_active >= p.esc.delay_samples
            and -p.esc.ay <= ay <= p.esc.ay and brake <= p.esc.brake
            and (code & FAULT_FREEZE_ESC) == 0  # a_x or a_y failed: the estimate is held
        )
        free = lo < u_last < hi  # a torque at its limit cannot follow the perturbation
        kmag = esc_update(state.esc, dd * kmean, dd * ax, enable, dd < 0.0, vx, free, p.esc)
    elif p.estimator == EST_SMC:
        kmag = smc_update(state.smc, dd * ax, p.smc) if active else state.smc.kappa_hat
    else:
        kmag = p.kappa_fixed
    if dd > 0.0 and sp.launch_slip > 0.0:  # at walking pace a slip speed, not a slip ratio
        s_launch = sp.launch_slip
        if sp.launch_fade > 0.0:  # (the held floor's arithmetic untouched when off)
            s_launch = s_launch * (1.0 - vx / sp.launch_fade)
        k_launch = s_launch / (vx if vx > V_EPS else V_EPS)
        if kmag < k_launch:
            kmag = k_launch if k_launch < sp.launch_kappa_max else sp.launch_kappa_max
    kmag *= lateral_scale(ay, p.a_kappa, p.a_0)  # the driver's map has the last word
    # --- activation (bumpless: u(k-1) = driver's request)
    started = flipped or (
        not active and wants_activation(kl, kr, kmag, d, vx, sp, sup.kl_prev, sup.kr_prev))
    sup.kl_prev = kl
    sup.kr_prev = kr
    if started:
        active = True
        dd = d
        sup.direction = d
        sup.t_active = 0.0
        sup.n_active = 0
        sup.u_prev = clip(u_drv, lo, hi)  # bumpless: the request as it was let through
        if p.estimator == EST_SMC:
            smc_reset(state.smc, d * ax, p.smc)
            kmag = state.smc.kappa_hat * lateral_scale(ay, p.a_kappa, p.a_0)
        sup.k_start = d * kmean  # the slip at the start, as a magnitude of the new direction
    k_target = kmag
    n_left = 0  # samples the reference still ramps after this one
    if active and sup.n_active < sp.ramp_samples and sup.k_start < kmag:
        # after a start from below the reference (a flip, a launch) the reference moves from
        # the slip at the start to the estimate over ramp_time: a step no wheel can follow
        # would only wind the tracking controller up
        kmag = sup.k_start + (kmag - sup.k_start) * (sup.n_active + 1) / sp.ramp_samples
        n_left = sp.ramp_samples - (sup.n_active + 1)
    kref = dd * kmag
    # the PID's slips scaled by the speed below its low_speed: the slip ratio's response to a
    # torque grows as 1 / v_x, so its loop gain would too (MPCConfig.low_speed_gain's twin)
    ps = vx / p.pid.v_low if vx < p.pid.v_low else 1.0
    if started and not p.use_mpc:
        pid_start(state.pid, ps * kmean, ps * kref, sup.u_prev, p.pid)
    state.kappa_ref = kref
    # --- tracking controller (its memory is updated every sample, also while inactive)
    if p.use_mpc:
        rv = slip_velocity_reference_scalar(kref, vx)
        du = mpc_update(state.mpc, wl, wr, vx, rv, rv, r_rear, p.mpc)  # type: ignore[arg-type]  # set when use_mpc
        if n_left > 0:  # the ramp is planned: the MPC sees it coming
            rt = slip_velocity_reference_scalar(dd * k_target, vx)
            du += mpc_ramp_preview(rv, rt, n_left, p.mpc)  # type: ignore[arg-type]
        v = sup.u_prev + du
    else:
        state.mpc.wl_prev = wl
        state.mpc.wr_prev = wr
        state.mpc.vx_prev = vx
        v = pid_output(state.pid, ps * kmean, ps * kref, p.pid) if active else 0.0
    if active:
        u = limit_torque(v, sup.u_prev, dd, sp, lo, hi, brake)
        if sp.feed_forward > 0.0 and sup.n_active < sp.ramp_samples and dd * kmean < kmag:
            # after a start from below the reference (a flip, a return) a share of the torque
            # the road carried in this direction is a feed-forward floor while the slip is
            # below the reference (the tracking controller alone builds it up in ~0.2 s)
            road = sup.road_drive if dd > 0.0 else sup.road_brake
            ff = dd * sp.feed_forward * road
            if dd * u < dd * ff and dd * ff <= dd * req:
                u = limit_torque(ff, sup.u_prev, dd, sp, lo, hi, brake)
        # hand back when the driver asks for less than the controller gives, or (controlled
        # hand-over; the paper's waits for the request) when the controller gives all the
        # motor has at this speed with the slip below the reference: the power envelope, not
        # the road, limits the torque
        cap = hi if dd > 0.0 else lo
        spent = sp.road_start and u == cap and dd * req >= dd * cap and dd * kmean < kmag
        if dd * req < dd * u or spent:
            u = clip(u_drv, lo, hi)
            # but not on the sample control starts (u = request there by construction:
            # rounding must not decide), nor within the hand-over after a predictive start
            # (counted in samples, as the ESC delay)
            active = started or sup.n_active < sp.handover_samples
        if active and not p.use_mpc:
            pid_integrate(state.pid, ps * kmean, ps * kref, v, u, p.pid)
        sup.t_active += sp.Ts
        if sup.n_active < INT32_MAX:
            sup.n_active += 1
    else:
        u = clip(u_drv, lo, hi)
    if sp.road_start:
        remember_road(sup, u, dd if active else d, active, sp)
    if p.use_mpc:
        mpc_actuator(state.mpc, u - u_last, p.mpc)  # type: ignore[arg-type]  # set when use_mpc
    sup.active = active
    sup.mode = MODE_ACTIVE if active else MODE_DRIVER
    sup.u_prev = u
    return u


class SlipControlStack:
    """Controller ``reset()`` / ``step(measurement) -> Command`` around :func:`stack_update`.

    Attributes
    ----------
    name : str
        One of ``mpc-esc``, ``mpc``, ``pid-smc``, ``pid``.
    config : ControllerConfig
        Settable at any time; takes effect at the next step.
    diagnostics : dict
        Per-step values for the recorder: ``kappa_hat``, ``xi``, ``mode`` (name), ``mode_id``,
        ``esc_enabled``, ``kappa_est``, ``kappa_ref``, ``smc_s``, ``stability_scale`` (torque
        cap of the stability layer, 1 = none), ``beta_est`` (rad), ``yaw_rate_error`` (rad/s),
        ``esc_hold`` (samples the ESC still rejects gradient samples), ``fault_code`` (the
        latched sensor faults, :mod:`.diagnosis`; 0: none).
    """

    def __init__(self, cp: ControllerParams) -> None:
        self.name = cp.name
        self._config = cp.config
        self.params: StackParams = cp.params  # type: ignore[assignment]
        self.state = StackState()
        self.reset()

    @property
    def config(self) -> ControllerConfig:
        return self._config

    @config.setter
    def config(self, cfg: ControllerConfig) -> None:
        if not isinstance(cfg, ControllerConfig):
            raise ConfigError(f"config: expected a ControllerConfig, got {type(cfg).__name__}")
        self.params = compile_params(cfg, self.name)
        self._config = cfg

    def update_config(self, changes: dict[str, Any]) -> None:
        """Merge nested ``changes`` (validated), e.g. ``{"mpc": {"P": 300, "N": 900}}``."""
        self.config = update_config(self._config, changes)

    def set_lateral_map(self, a_kappa: float, a_0: float) -> None:
        """Change the lateral map while running (driver's rotary switch); next step uses it."""
        check_lateral(a_kappa, a_0)
        self.update_config({"lateral": {"a_kappa": a_kappa, "a_0": a_0}})

    def select_lateral_position(self, index: int) -> None:
        """Select rotary-switch position ``index`` of ``config.lateral.positions``."""
        pos = self._config.lateral.positions
        if not 0 <= index < len(pos):
            raise ControllerError(
                f"lateral position: expected an index in [0, {len(pos)}), got {index}"
            )
        self.set_lateral_map(*pos[index])

    def set_esc_enabled(self, on: bool) -> None:
        """Let the extremum seeking run (True) or hold its estimate (False); kept over reset()."""
        self.state.esc.on = bool(on)

    def reset(self) -> None:
        reset_state(self.state, self.params)

    def step(self, measurement: Measurement) -> Command:
        return stack_command(self.state, measurement, self.params)

    @property
    def diagnostics(self) -> dict[str, Any]:
        s = self.state
        est = self.params.estimator
        return {
            "kappa_hat": s.esc.kappa_hat if est == EST_ESC else (
                s.smc.kappa_hat if est == EST_SMC else self.params.kappa_fixed),
            "xi": s.esc.xi,
            "mode": MODE_NAMES[s.sup.mode],
            "mode_id": s.sup.mode,
            "esc_enabled": s.esc.enabled,
            "kappa_est": s.kappa_est,
            "kappa_ref": s.kappa_ref,
            "smc_s": s.smc.s,
            "stability_scale": s.stab.scale,
            "beta_est": s.stab.beta,
            "yaw_rate_error": s.stab.yaw_error,
            "esc_hold": s.esc.hold,
            "vx_est": s.vx,
            "vx_var": s.speed.var,
            "fault_code": s.diag.code,
        }


class PassThrough:
    """Controller ``none``: the driver's request within the torque limits; NaN request -> 0."""

    name = "none"

    def __init__(self, cp: ControllerParams) -> None:
        self._config = cp.config
        self.params: SupervisorParams = cp.params  # type: ignore[assignment]

    @property
    def config(self) -> ControllerConfig:
        return self._config

    @config.setter
    def config(self, cfg: ControllerConfig) -> None:
        self.params = supervisor_params(cfg.model, cfg.limits, cfg.supervisor)
        self._config = cfg

    def reset(self) -> None:
        pass

    def step(self, measurement: Measurement) -> Command:
        return Command(driver_torque(measurement.torque_request, self.params), False, 0.0)

    @property
    def diagnostics(self) -> dict[str, Any]:
        return dict(PASS_THROUGH_DIAGNOSTICS)


#: The pass-through's diagnostics, the same every sample.
PASS_THROUGH_DIAGNOSTICS: dict[str, Any] = {
    "kappa_hat": 0.0, "xi": 0.0, "mode": "driver", "mode_id": MODE_DRIVER, "esc_enabled": False,
    "kappa_est": 0.0, "kappa_ref": 0.0, "smc_s": 0.0, "stability_scale": 1.0, "beta_est": 0.0,
    "yaw_rate_error": 0.0, "esc_hold": 0, "fault_code": 0}


def make_controller(
    name: str, params: ControllerConfig | dict[str, Any] | None = None
) -> SlipControlStack | PassThrough:
    """Build controller ``name`` (``mpc-esc``, ``mpc``, ``pid-smc``, ``pid``, ``none``).

    ``params`` is a ControllerConfig or a (partial) dict validated into one (ConfigError naming
    the field on bad input).
    """
    if isinstance(params, ControllerConfig):
        cfg = params
    elif params is None or isinstance(params, dict):
        cfg = controller_config(params)
    else:
        raise ConfigError(
            f"params: expected a ControllerConfig or dict, got {type(params).__name__}"
        )
    return controller_from(controller_params(name, cfg))


def controller_from(cp: ControllerParams) -> SlipControlStack | PassThrough:
    """The Python controller of the resolved ``cp`` (equal to :func:`make_controller` of its
    name and configuration)."""
    return PassThrough(cp) if cp.name == "none" else SlipControlStack(cp)
