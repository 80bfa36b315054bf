"""Generation: render the C99 sources of one controller of the stack from Jinja2 templates.

The controller's maths is not in the templates: :func:`step_source` translates the Python step
function :func:`wheelslip.control.stack.stack_step` (and every block function it calls) into C
with :mod:`.translate`, and writes ``wheelslip_ctrl_reset`` from the state dataclasses' reset
values. The templates hold the glue: headers, the structs of :mod:`.layout`, the constants, the
public entry points and the run-time setters.

:func:`generate` writes ``wheelslip_ctrl.h``, ``wheelslip_ctrl.c``, ``main.c`` (smoke test),
``wheelslip_bench.c`` (timing helper), a ``Makefile`` and ``manifest.json`` into a directory. The
parameters come from :func:`wheelslip.control.stack.compile_params`, the same function the Python
controller uses, and are written as ``#define`` constants with 17 significant digits (``repr``), so
the compiled double build sees exactly the Python values. Nothing is compiled here (see
:mod:`.builder`).
"""

from __future__ import annotations

import json
import math
import platform
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import jinja2

from ..config import config_hash
from ..control import supervisor as _sup
from ..control.config import ControllerConfig
from ..control.diagnosis import FAULTS
from ..control.esc import ESCParams
from ..control.mpc import MPCParams
from ..control.sliding_mode import SMCParams
from ..control.stack import (
    CONTROLLER_NAMES,
    EST_ESC,
    EST_SMC,
    StackParams,
    StackState,
    compile_params,
    stack_step,
)
from ..control.state import is_kept, reset_param
from ..control.supervisor import MODE_NAMES, SupervisorParams
from ..errors import CodegenError
from ..rules import SLIP_CLAMP
from ..slip import V_EPS
from ..version import __version__
from .layout import (
    INPUT_FIELDS,
    MPC_MAX_DELAY,
    N_GAIN,
    N_WHEELS,
    OUTPUT_FIELDS,
    SETTER_FIELDS,
    STATE_FIELDS,
    struct_sizes,
)
from .translate import Target, Translator, _hints, _strip_optional, c_real, state_fields

#: Controllers that can be exported (``none`` has no logic to export).
TARGETS = tuple(n for n in CONTROLLER_NAMES if n != "none")
DESCRIPTIONS = {
    "mpc-esc": "MPC gain law + extremum seeking + lateral map + supervisor",
    "mpc": "MPC gain law with a fixed slip reference + lateral map + supervisor",
    "pid-smc": "PID + sliding-mode optimal-slip search + lateral map + supervisor (baseline)",
    "pid": "PID with a fixed slip reference + lateral map + supervisor",
}

#: Compiler flags of every build: strict C99, optimisation, and no FMA contraction
#: (an FMA rounds once where Python rounds twice, which breaks the 1e-9 N m equality).
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-ffp-contract=off")
#: Added for the float build; -Wdouble-promotion proves that no double arithmetic is left in it.
FLOAT_FLAGS = ("-DWHEELSLIP_FLOAT", "-Wdouble-promotion")
SHARED_FLAGS = ("-shared", "-fPIC")
#: The hostile-input test's sanitizers: any undefined behaviour or bad access stops it.
SANITIZE_FLAGS = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g")
LIB_NAMES = {"double": "libwheelslip_ctrl.so", "float": "libwheelslip_ctrl_float.so"}
SOURCES = ("wheelslip_ctrl.h", "wheelslip_ctrl.c", "main.c", "fuzz.c", "wheelslip_bench.c",
           "Makefile")


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("wheelslip.codegen", "templates"),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["c_real"] = c_real
    return env


def c_samples_until(delay: float, ts: float) -> int:
    """:func:`wheelslip.control.supervisor.samples_until`, refusing delays the C cannot count."""
    if not math.isfinite(delay) or delay / ts > _sup.MAX_DELAY_SAMPLES:
        raise CodegenError(
            f"esc.activation_delay: expected a finite delay of at most {_sup.MAX_DELAY_SAMPLES} "
            f"samples for the C export, got {delay} s"
        )
    return _sup.samples_until(delay, ts)


def _constants(
    p: StackParams, cfg: ControllerConfig
) -> tuple[list[dict[str, Any]], dict[tuple[type, str], str]]:
    """Groups of ``{cname, value, literal, comment}``: every number the C code uses, and the
    binding ``(parameter class, field) -> WSC_ name`` of the rows given as a path into
    :class:`~wheelslip.control.stack.StackParams` (``"esc.b0"``), which the translator uses."""
    est = p.estimator
    search = cfg.esc if est != EST_SMC else cfg.smc
    groups: list[tuple[str, list[tuple[str, float | int | str, str]]]] = [
        ("supervisor and slip estimation", [
            ("TS", "sup.Ts", "sample time (s)"),
            ("V_EPS", V_EPS, "smallest speed in slip denominators (m/s)"),
            ("V_MIN", "sup.v_min", "no slip control below this vx_est (m/s)"),
            ("DEADBAND", "sup.deadband", "|request| below this is neutral (N m)"),
            ("HOLD_SAMPLES", "sup.hold_samples", "samples the torque is held on bad input"),
            ("TORQUE_MIN", "sup.torque_min", "most negative torque (N m)"),
            ("TORQUE_MAX", "sup.torque_max", "largest torque (N m)"),
            ("GEAR", "sup.gear", "motor-to-wheel gear ratio (-)"),
            ("POWER_MAX", "sup.power_max", "motor drive power limit (W), 0: none"),
            ("REGEN_POWER_MAX", "sup.regen_power_max", "regenerative power limit (W), 0: none"),
            ("DU_MAX", "sup.du_max", "rate limit per sample (N m)"),
            ("COUNTER", "sup.counter", "drive torque allowed against the hydraulic brakes (N m)"),
            ("LEAD", "sup.lead", "predictive activation: slip extrapolated this many samples"),
            ("LEAD_V_MIN", "sup.lead_v_min", "no predicted activation below this speed (m/s)"),
            ("HANDOVER_SAMPLES", "sup.handover_samples",
             "output held to the request for this many samples after a start"),
            ("KEEP_FLIP", "sup.keep_flip", "1: a direction flip under control keeps control"),
            ("ROAD_START", "sup.road_start", "1: a request passes at once up to the road's torque"),
            ("ROAD_RATE", "sup.road_rate", "Ts / tau of the road-torque memory (-)"),
            ("ROAD_SETTLE", "sup.road_settle", "samples after a start before it follows"),
            ("ROAD_PRIOR", "sup.road_prior", "torque passed at once, road unknown (N m)"),
            ("RAMP", "sup.ramp", "rise per sample beyond the road's torque (N m)"),
            ("RAMP_SAMPLES", "sup.ramp_samples", "samples of the reference ramp after a start"),
            ("LAUNCH_SLIP", "sup.launch_slip", "least slip speed of the traction reference (m/s)"),
            ("LAUNCH_KAPPA_MAX", "sup.launch_kappa_max", "largest slip of that floor (-)"),
            ("FEED_FORWARD", "sup.feed_forward", "share of the road's torque after a start (-)"),
            ("PID_V_LOW", "pid.v_low", "PID: below this speed its slips are scaled (m/s)"),
        ]),
        ("input plausibility (a finite value beyond these takes the bad-input path)", [
            ("PLAUS_ON", "plaus.on", "1: check the inputs' ranges and the wheels' rate"),
            ("PLAUS_WHEEL_SPEED_MAX", "plaus.wheel_speed_max", "largest |wheel speed| (rad/s)"),
            ("PLAUS_WHEEL_STEP_MAX", "plaus.wheel_step_max", "largest wheel-speed step (rad/s)"),
            ("PLAUS_SPEED_MAX", "plaus.speed_max", "largest |vx_est| (m/s)"),
            ("PLAUS_ACCEL_MAX", "plaus.accel_max", "largest |a_x|, |a_y| (m/s^2)"),
            ("PLAUS_YAW_RATE_MAX", "plaus.yaw_rate_max", "largest |yaw rate| (rad/s)"),
            ("PLAUS_STEERING_MAX", "plaus.steering_max", "largest |steering| (rad)"),
        ]),
        ("sensor fault detection and diagnosis (the cross-checks of wheelslip.control.diagnosis)", [
            ("DIAG_ON", "diag.on", "1: run the checks and the degraded modes"),
            ("DIAG_TS", "diag.Ts", "sample time (s)"),
            ("DIAG_V_MIN", "diag.v_min", "the checks run above this speed (m/s)"),
            ("DIAG_HALF_TRACK_FRONT", "diag.half_track_front", "half the front track (m)"),
            ("DIAG_HALF_TRACK_REAR", "diag.half_track_rear", "half the rear track (m)"),
            ("DIAG_WHEELBASE", "diag.wheelbase", "wheelbase L (m)"),
            ("DIAG_STEP", "diag.step", "largest wheel-speed step in a sample (rad/s)"),
            ("DIAG_AWAY_SAMPLES", "diag.away_samples", "samples a jump may stay away"),
            ("DIAG_JUMP_COUNT", "diag.jump_count", "jumps (leaky count) of an erratic wheel"),
            ("DIAG_JUMP_LEAK", "diag.jump_leak", "the count's decay per sample"),
            ("DIAG_STUCK_DV", "diag.stuck_dv", "speed change that shows a wheel stuck (m/s)"),
            ("DIAG_RATIO_TOL", "diag.ratio_tol", "a low wheel's tolerance, share of v (-)"),
            ("DIAG_SPEED_TOL", "diag.speed_tol", "its absolute part (m/s)"),
            ("DIAG_FREE_SAMPLES", "diag.free_samples", "samples after brake/drive to be free"),
            ("DIAG_FREE_TORQUE", "diag.free_torque", "rear wheels free below this (N m)"),
            ("DIAG_AX_FREE_SAMPLES", "diag.ax_free_samples", "samples after a brake: a_x check"),
            ("DIAG_CONFIRM_SAMPLES", "diag.confirm_samples", "samples a check must fail"),
            ("DIAG_PRED_SAMPLES", "diag.pred_samples", "samples the a_x observer predicts alone"),
            ("DIAG_FRONT_JUMP", "diag.front_jump", "front wheels' changes apart: a step (m/s)"),
            ("DIAG_LT_FRONT", "diag.lt_front", "load onto the outer front wheel per a_y (kg)"),
            ("DIAG_LT_REAR", "diag.lt_rear", "the same at the rear (kg)"),
            ("DIAG_L1", "diag.l1", "a_x observer: speed gain (-)"),
            ("DIAG_L2", "diag.l2", "a_x observer: offset gain (1/s)"),
            ("DIAG_AX_MAX", "diag.ax_max", "a_x offset tolerated (m/s^2)"),
            ("DIAG_LAG", "diag.lag", "Ts / tau of the yaw and a_y residuals (-)"),
            ("DIAG_YAW_TOL", "diag.yaw_tol", "yaw-rate residual tolerated (rad/s)"),
            ("DIAG_YAW_REL", "diag.yaw_rel", "plus this share of |yaw rate| (-)"),
            ("DIAG_AY_TOL", "diag.ay_tol", "|a_y - r v| tolerated on a straight (m/s^2)"),
            ("DIAG_STRAIGHT_STEER", "diag.straight_steer", "|steering| of a straight (rad)"),
            ("DIAG_STRAIGHT_YAW", "diag.straight_yaw", "|yaw rate| of a straight (rad/s)"),
            ("DIAG_STEER_LAG", "diag.steer_lag", "Ts / tau of the steering's yaw rate (-)"),
            ("DIAG_STEER_MARGIN", "diag.steer_margin", "yaw beyond a neutral car's (-)"),
            ("DIAG_YAW_TURN", "diag.yaw_turn", "least |yaw rate| of the steering check (rad/s)"),
            ("DIAG_SLIDE_TOL", "diag.slide_tol", "|a_y - r v| of a sliding car (m/s^2)"),
            ("DIAG_STEER_MIN", "diag.steer_min", "steady steering that must turn the car (rad)"),
            ("DIAG_AY_SMALL", "diag.ay_small", "'no turning': |a_y|, |r| v below (m/s^2)"),
            ("DIAG_CAP", "diag.cap", "stability cap with a yaw, a_y or steering fault (-)"),
            ("DIAG_FALLBACK", "diag.fallback", "fallback share of the torque limits (-)"),
            ("DIAG_FALLBACK_STEP", "diag.fallback_step", "the fallback ramp's step (-)"),
        ]),
        ("speed estimator (Kalman filter of a_x and the plausible wheel speeds)", [
            ("SPEED_ON", "speed.on", "1: estimate vx; 0: the front-wheel speed"),
            ("SPEED_TS", "speed.Ts", "sample time (s)"),
            ("SPEED_RADIUS", "speed.radius", "rear rolling radius at the static load (m)"),
            ("SPEED_LOAD_REAR", "speed.load_rear", "rear radius change per N of load (1/N)"),
            ("SPEED_LOAD_FRONT", "speed.load_front", "front radius change per N of load (1/N)"),
            ("SPEED_FRONT_RATIO", "speed.front_ratio", "front over rear radius, static (-)"),
            ("SPEED_LOAD_AX", "speed.load_ax", "load onto each rear wheel per m/s^2 (kg)"),
            ("SPEED_AERO_REAR", "speed.aero_rear", "downforce per rear wheel per (m/s)^2 (kg/m)"),
            ("SPEED_AERO_FRONT", "speed.aero_front", "the same per front wheel (kg/m)"),
            ("SPEED_PER_SPEED2", "speed.per_speed2", "radius growth per (m/s)^2 (s^2/m^2)"),
            ("SPEED_Q", "speed.q", "process variance per sample (m^2/s^2)"),
            ("SPEED_R", "speed.r", "wheel-speed variance (m^2/s^2)"),
            ("SPEED_FREE_TORQUE", "speed.free_torque", "rear wheels trusted below (N m)"),
            ("SPEED_GATE2", "speed.gate2", "innovation gate squared (-)"),
            ("SPEED_TOL2", "speed.tol2", "relative gate tolerance squared (-)"),
            ("SPEED_RECOVER_SAMPLES", "speed.recover_samples", "gated samples before restart"),
        ]),
        ("stability layer", [
            ("STAB_ON", "stab.on", "1: the layer caps the torque"),
            ("STAB_TS", "stab.Ts", "sample time (s)"),
            ("STAB_WHEELBASE", "stab.wheelbase", "wheelbase L (m)"),
            ("STAB_CG_TO_REAR", "stab.cg_to_rear", "CoG to rear axle b (m)"),
            ("STAB_UNDERSTEER", "stab.understeer", "understeer gradient K_us (rad s^2/m)"),
            ("STAB_V_MIN", "stab.v_min", "layer inactive below this speed (m/s)"),
            ("STAB_LEAK", "stab.leak", "Ts / tau of the sideslip integrator (-)"),
            ("STAB_LAG", "stab.lag", "Ts / tau of the yaw-rate reference (-)"),
            ("STAB_YAW_TOL", "stab.yaw_tol", "tolerated oversteer yaw rate (rad/s)"),
            ("STAB_ALPHA_MAX", "stab.alpha_max", "tolerated rear slip angle (rad)"),
            ("STAB_KAPPA_MAX", "stab.kappa_max", "tolerated rear slip magnitude (-)"),
            ("STAB_CUT_GAIN", "stab.cut_gain", "torque fraction cut per unit excess (-)"),
            ("STAB_RECOVER", "stab.recover", "torque scale given back per sample (-)"),
            ("STAB_PATH_CHECK", "stab.path_check", "1: also the yaw rate beyond the path's"),
        ]),
        ("defaults of the run-time parameters (setters)", [
            ("A_KAPPA", "a_kappa", "lateral map: reduction starts (m/s^2)"),
            ("A_0", "a_0", "lateral map: reference reaches 0 (m/s^2)"),
            ("KAPPA_MIN", search.kappa_min, "lower end of the slip search range (-)"),
            ("KAPPA_MAX", search.kappa_max, "upper end of the slip search range (-)"),
            ("KAPPA_INIT", search.kappa_init, "initial estimate of the slip search (-)"),
            ("ESC_KAPPA_INIT", "esc.prior", "ESC estimate after reset (-)"),
            ("SMC_KAPPA_INIT", "smc.kappa_init", "SMC estimate after reset (-)"),
        ]),
    ]
    if est == EST_ESC:
        groups.append(("extremum seeking: 2nd-order Butterworth high-pass biquads, integrator", [
            ("ESC_TS", "esc.Ts", "sample time (s)"),
            ("ESC_DPHASE", "esc.dphase", "perturbation phase step omega_p Ts (rad)"),
            ("ESC_AMPLITUDE", "esc.amplitude", "perturbation amplitude, or its floor (-)"),
            ("ESC_AMPLITUDE_RATIO", "esc.amplitude_ratio",
             "perturbation amplitude per unit of the estimate, 0 = fixed (-)"),
            ("ESC_GAIN", "esc.gain", "integrator gain"),
            ("ESC_NORM_GAIN", "esc.norm_gain",
             "gain on the normalised gradient, 0 = ESC_GAIN (1/s)"),
            ("ESC_DITHER_BIAS", "esc.dither_bias",
             "perturbation centred this share of amplitude^2 / estimate above the estimate (-)"),
            ("ESC_B0", "esc.b0", "high-pass numerator b0"),
            ("ESC_B1", "esc.b1", "high-pass numerator b1"),
            ("ESC_B2", "esc.b2", "high-pass numerator b2"),
            ("ESC_A1", "esc.a1", "high-pass denominator a1 (a0 = 1)"),
            ("ESC_A2", "esc.a2", "high-pass denominator a2"),
            ("ESC_DELAY", "esc_delay", "ESC runs after control is active for (s)"),
            ("ESC_DELAY_SAMPLES", "esc_delay_samples",
             "first n with (((0 + Ts) + Ts) ... n times) >= ESC_DELAY in double"),
            ("ESC_AY", "esc_ay", "ESC off above this |a_y| (m/s^2)"),
            ("ESC_BRAKE", "esc_brake", "ESC off above this brake pedal (-)"),
            ("ESC_SYMMETRIC", "esc.symmetric", "1: estimates in ISO slip"),
            ("ESC_COUPLING", "esc.coupling", "share of an update given to the other direction (-)"),
            ("ESC_ROBUST", "esc.robust", "1: gate, rate limit, bound fallback"),
            ("ESC_GATE_SLIP", "esc.gate_slip",
             "|H(kappa)| above this times the amplitude rejects the sample (-)"),
            ("ESC_GATE_A2", "esc.gate_a2", "H(a_x)^2 above this x its mean square rejects (-)"),
            ("ESC_FLOOR2", "esc.floor2", "smallest mean square of H(a_x) in the gate (m^2/s^4)"),
            ("ESC_MS_RATE", "esc.ms_rate", "Ts / tau of the mean square of H(a_x) (-)"),
            ("ESC_HOLD_SAMPLES", "esc.hold_samples", "samples rejected after a gate violation"),
            ("ESC_DK_MAX", "esc.dk_max", "largest change of the estimate per sample (-)"),
            ("ESC_BOUND_SAMPLES", "esc.bound_samples", "samples at a bound before the fallback"),
            ("ESC_BOOST", "esc.boost", "gain factor for a consistent gradient, 1 = off (-)"),
            ("ESC_SNR_RATE", "esc.snr_rate", "Ts / tau of the gradient's mean and mean square (-)"),
            ("ESC_LEARN_SAMPLES", "esc.learn_samples",
             "own adapting samples after which a direction no longer follows the other"),
            ("ESC_LEARN_STEP", "esc.learn_step", "fall of the followed share per sample (-)"),
            ("ESC_SLOPE_RATE", "esc.slope_rate",
             "share of a step given to the slope over speed (-)"),
            ("ESC_V_REF", "esc.v_ref", "speed of the estimates at zero slope term (m/s)"),
            ("ESC_INV_V_SCALE", "esc.inv_v_scale", "1 / speed of one unit of slope (s/m)"),
        ]))
    elif est == EST_SMC:
        groups.append(("sliding-mode optimal-slip search", [
            ("SMC_TS", "smc.Ts", "sample time (s)"),
            ("SMC_U0", "smc.U0", "reference slip rate (1/s)"),
            ("SMC_PI_OVER_ALPHA", "smc.pi_over_alpha", "pi / surface spacing (s^2/m)"),
            ("SMC_RHO_RATE", "smc.rho_rate", "ramp rate of rho (m/s^3)"),
        ]))
    else:
        groups.append(("fixed slip reference", [
            ("KAPPA_FIXED", "kappa_fixed", "slip reference magnitude (-)"),
        ]))
    if p.use_mpc:
        m = p.mpc
        assert m is not None  # compile_params builds it whenever use_mpc
        groups.append((f"MPC gain K (Riccati, N = {cfg.mpc.N}), du = -K (x - x_r)", [
            ("MPC_K0", "mpc.k0", "on d omega_L (N m s/rad)"),
            ("MPC_K1", "mpc.k1", "on d omega_R (N m s/rad)"),
            ("MPC_K2", "mpc.k2", "on d v_x (N m s/m)"),
            ("MPC_K3", "mpc.k3", "on the left slip-velocity error (N m s/m)"),
            ("MPC_K4", "mpc.k4", "on the right slip-velocity error (N m s/m)"),
            ("MPC_KT", "mpc.kt", "on the torque increment at the wheels (-)"),
            *((f"MPC_KZ{j}", m.kz[j], f"on du(k-{j + 1}) in the delay line (-)")
              for j in range(m.d)),
            ("MPC_D", "mpc.d", "actuator + measurement delay of the model (samples)"),
            ("MPC_N_PREVIEW", "mpc.n_preview", "samples of a reference ramp previewed (0: off)"),
            ("MPC_A", "mpc.a", "pole of the actuator lag of the model (-)"),
            ("MPC_V_GAIN", "mpc.v_gain", "below this speed the error is scaled up (m/s)"),
            ("MPC_V_FLOOR", "mpc.v_floor", "speed at which that scaling is held (m/s)"),
        ]))
    else:
        groups.append(("PID on the mean rear slip, back-calculation anti-windup", [
            ("PID_TS", "pid.Ts", "sample time (s)"),
            ("PID_KP", "pid.kp", "proportional gain (N m)"),
            ("PID_KI", "pid.ki", "integral gain (N m/s)"),
            ("PID_KD", "pid.kd", "derivative gain (N m s)"),
            ("PID_TAU_D", "pid.tau_d", "derivative filter time constant (s)"),
            ("PID_T_TRACK", "pid.t_track", "anti-windup tracking time (s)"),
        ]))
    out = []
    binding: dict[tuple[type, str], str] = {}
    for title, items in groups:
        rows = []
        for name, value, comment in items:
            if isinstance(value, str):  # a path: bind the parameter to this constant
                owner: Any = p
                *parents, attr = value.split(".")
                for part in parents:
                    owner = getattr(owner, part)
                binding[(type(owner), attr)] = f"WSC_{name}"
                value = getattr(owner, attr)
                value = int(value) if isinstance(value, bool) else value
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise CodegenError(f"parameter WSC_{name}: expected a number, got {value!r}")
            if isinstance(value, float) and not math.isfinite(value):
                raise CodegenError(
                    f"parameter WSC_{name} ({comment}): expected a finite value for the C export, "
                    f"got {value!r}"
                )
            literal = str(value) if isinstance(value, int) else c_real(value)
            rows.append({"cname": f"WSC_{name}", "value": value, "literal": literal,
                         "comment": comment})
        out.append({"title": title, "rows": rows})
    return out, binding


#: Parameters the C setters change at run time: the translated code reads the struct's copy.
_GAIN_ROW = "WSC_MPC_GAINS[s->gain_set]"
RUNTIME_BINDING: dict[tuple[type, str], str] = {
    (StackParams, "a_kappa"): "s->a_kappa",
    (StackParams, "a_0"): "s->a_0",
    (ESCParams, "kappa_min"): "s->kappa_min",
    (ESCParams, "kappa_max"): "s->kappa_max",
    (SMCParams, "kappa_min"): "s->kappa_min",
    (SMCParams, "kappa_max"): "s->kappa_max",
    (SupervisorParams, "torque_min"): "s->torque_min",
    (SupervisorParams, "torque_max"): "s->torque_max",
    **{(MPCParams, f"k{i}"): f"{_GAIN_ROW}[{i}]" for i in range(N_GAIN)},
    (MPCParams, "kt"): f"{_GAIN_ROW}[{N_GAIN}]",
    (MPCParams, "kz"): f"({_GAIN_ROW} + {N_GAIN + 1})",
}
#: Module constants the C names (the others are written as literals).
C_NAMES = {
    **{f"MODE_{m.upper()}": f"WHEELSLIP_MODE_{m.upper()}" for m in MODE_NAMES},
    "INT32_MAX": "INT32_MAX",
    **{f"FAULT_{f.name}": f"WHEELSLIP_FAULT_{f.name}" for f in FAULTS},
    "V_EPS": "WSC_V_EPS",
}


def _state_target() -> dict[type, str]:
    """Each state dataclass of the stack -> the prefix of its fields in the C struct."""
    hints = _hints(StackState, "StackState")
    out: dict[type, str] = {StackState: ""}
    for name, t in hints.items():
        t = _strip_optional(t)
        if isinstance(t, type) and t.__name__.endswith("State"):
            out[t] = name + "_"
    return out


def _preview_binding(p: StackParams) -> dict[tuple[type, str], str]:
    """The ramp preview table sits in the gain row after the delay line's gains."""
    d = p.mpc.d if p.use_mpc and p.mpc is not None else 0
    return {(MPCParams, "preview"): f"({_GAIN_ROW} + {N_GAIN + 1 + d})"}


def target_for(p: StackParams, binding: dict[tuple[type, str], str]) -> Target:
    """The translator's target for one export: constants, run-time fields, static layout."""
    return Target(
        states=_state_target(),
        params={**binding, **RUNTIME_BINDING, **_preview_binding(p)},
        static={(StackParams, "use_mpc"): p.use_mpc, (StackParams, "estimator"): p.estimator},
        names=C_NAMES,
        preprocessor={"FLOAT_BUILD": "WHEELSLIP_FLOAT"},
    )


def _c_value(value: Any) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    return c_real(value)


def check_state_layout(target: Target) -> None:
    """The C struct (:data:`.layout.STATE_FIELDS`) holds exactly the Python state's fields (same
    names, kinds and array lengths) plus the setters' copies of parameters; CodegenError else."""
    py = {}
    for cname, f, _owner in state_fields(StackState, target):
        value = f.default_factory() if callable(f.default_factory) else f.default
        kind = "real" if isinstance(value, float | list) else "int"
        py[cname] = (kind, len(value) if isinstance(value, list) else 0)
    c = {f.name: (f.kind, f.length) for f in STATE_FIELDS if f.name not in SETTER_FIELDS}
    if py != c:
        diff = sorted(set(py.items()) ^ set(c.items()))
        raise CodegenError(
            "C state layout: codegen/layout.py STATE_FIELDS and the Python state dataclasses "
            f"differ in {diff} (add the field to both)"
        )


def reset_lines(target: Target, kept: bool = False) -> list[str]:
    """C statements of ``wheelslip_ctrl_reset`` (``kept``: of the init-only fields), from the
    state dataclasses' reset values."""
    params_of: dict[type, type] = {}
    for name, t in _hints(StackParams, "StackParams").items():
        state = next((c for c, pre in target.states.items() if pre == name + "_"), None)
        if state is not None:
            params_of[state] = _strip_optional(t)
    out = []
    for cname, f, owner in state_fields(StackState, target):
        if is_kept(f) != kept:
            continue
        src = reset_param(f)
        if src is not None:
            key = (params_of[owner], src)
            if key not in target.params:
                raise CodegenError(f"reset of {cname}: no C constant is bound to "
                                   f"{key[0].__name__}.{src}")
            out.append(f"s->{cname} = {target.params[key]};")
            continue
        value = f.default_factory() if callable(f.default_factory) else f.default
        if isinstance(value, list):
            if any(v != value[0] for v in value):
                raise CodegenError(f"reset of {cname}: expected one value for the whole array")
            out.append(f"for (j = 0; j < {len(value)}; ++j) {{ s->{cname}[j] = "
                       f"{_c_value(value[0])}; }}")
        else:
            out.append(f"s->{cname} = {_c_value(value)};")
    return out


def step_source(p: StackParams, binding: dict[tuple[type, str], str]) -> str:
    """The C of :func:`~wheelslip.control.stack.stack_step` and the functions it calls, for the
    controller layout of ``p`` (only its blocks), translated from the Python source."""
    tr = Translator(target_for(p, binding))
    tr.function(stack_step)
    return tr.source()


def _gain_sets(p: StackParams, cfg: ControllerConfig, name: str,
               extra: Sequence[tuple[ControllerConfig, str]]) -> list[dict[str, Any]]:
    """Rows ``k0..k4, kt, kz0..`` of the MPC gain sets: the exported configuration, then each
    extra ``(config, label)``, whose actuator model must match (only P, Q, R, N may differ)."""
    if not p.use_mpc or p.mpc is None:
        if extra:
            raise CodegenError(f"--gain-set: controller {name} has no MPC gains to select")
        return [{"label": "PID: no MPC gains", "literals": ["WS_C(0.0)"] * 6, "mpc": None}]
    rows = []
    for c, label in ((cfg, "the exported configuration"), *extra):
        q = compile_params(c, name)
        m = q.mpc
        assert m is not None
        if (m.d, m.a, q.speed.radius, m.v_gain, m.v_floor) != (
                p.mpc.d, p.mpc.a, p.speed.radius, p.mpc.v_gain, p.mpc.v_floor):
            raise CodegenError(
                f"--gain-set {label}: expected the same prediction model as the exported "
                f"configuration (delay {p.mpc.d} samples, lag pole {p.mpc.a:.6g}, radius "
                f"{p.speed.radius:g} m), got {m.d}, {m.a:.6g}, {q.speed.radius:g}; a gain set "
                "may change [controller.mpc] only"
            )
        if m.n_preview != p.mpc.n_preview:
            raise CodegenError(
                f"--gain-set {label}: expected the reference preview of the exported "
                f"configuration ({p.mpc.n_preview} samples), got {m.n_preview}"
            )
        vals = [m.k0, m.k1, m.k2, m.k3, m.k4, m.kt, *m.kz[: m.d], *m.preview]
        mp = c.mpc
        rows.append({"label": f"P={mp.P} Q={mp.Q} R={mp.R} N={mp.N}, {label}",
                     "literals": [c_real(v) for v in vals],
                     "mpc": {"P": mp.P, "Q": mp.Q, "R": mp.R, "N": mp.N, "source": label}})
    return rows


def _context(cfg: ControllerConfig, name: str,
             gain_sets: Sequence[tuple[ControllerConfig, str]] = ()) -> dict[str, Any]:
    if name not in TARGETS:
        raise CodegenError(f"controller: expected one of {', '.join(TARGETS)}, got {name!r}")
    if not isinstance(cfg, ControllerConfig):
        raise CodegenError(f"config: expected a ControllerConfig, got {type(cfg).__name__}")
    p = compile_params(cfg, name)
    if p.estimator == EST_ESC:
        c_samples_until(cfg.esc.activation_delay, cfg.model.Ts)  # refuses what C cannot count
    constants, binding = _constants(p, cfg)
    target = target_for(p, binding)
    check_state_layout(target)
    est = {EST_ESC: "esc", EST_SMC: "smc"}.get(p.estimator, "fixed")
    search = cfg.esc if p.estimator != EST_SMC else cfg.smc
    blocks = ["MPC" if p.use_mpc else "PID", {"esc": "ESC", "smc": "SMC"}.get(est, "fixed ref")]
    return {
        "name": name,
        "description": DESCRIPTIONS[name],
        "version": __version__,
        "config_hash": config_hash(cfg),
        "use_mpc": p.use_mpc,
        "mpc_d": p.mpc.d if p.use_mpc and p.mpc is not None else 0,
        "mpc_row": (6 + p.mpc.d + p.mpc.n_preview) if p.use_mpc and p.mpc is not None else 6,
        "mpc_max_delay": MPC_MAX_DELAY,
        "estimator": est,
        "blocks": blocks,
        "constants": constants,
        "step_functions": step_source(p, binding),
        "reset_lines": reset_lines(target),
        "init_lines": reset_lines(target, kept=True),
        "gain_sets": _gain_sets(p, cfg, name, gain_sets),
        "modes": MODE_NAMES,
        "faults": FAULTS,
        "structs": [
            {"ctype": "wheelslip_ctrl_inputs", "fields": INPUT_FIELDS,
             "comment": "one controller sample of input"},
            {"ctype": "wheelslip_ctrl_outputs", "fields": OUTPUT_FIELDS,
             "comment": "the command and its telemetry"},
            {"ctype": "wheelslip_ctrl_state", "fields": STATE_FIELDS,
             "comment": "all memory of the controller; read-only for the caller, use the setters"},
        ],
        "ts": p.sup.Ts,
        "hold_samples": p.sup.hold_samples,
        "torque_min": p.sup.torque_min,
        "torque_max": p.sup.torque_max,
        "radius": p.speed.radius,
        "kappa_init": search.kappa_init,
        "kappa_min": search.kappa_min,
        "kappa_max": search.kappa_max,
        "has_estimate": est != "fixed",
        "state_reals": [f for f in STATE_FIELDS if f.kind == "real"],
        "slip_clamp": SLIP_CLAMP,
        "cflags": CFLAGS,
        "float_flags": FLOAT_FLAGS,
        "shared_flags": SHARED_FLAGS,
        "sanitize_flags": SANITIZE_FLAGS,
        "lib_double": LIB_NAMES["double"],
        "lib_float": LIB_NAMES["float"],
    }


def generate(
    config: ControllerConfig,
    out_dir: str | Path,
    *,
    controller: str = "mpc-esc",
    source: dict[str, Any] | None = None,
    gain_sets: Sequence[tuple[ControllerConfig, str]] = (),
) -> Path:
    """Write the C sources, Makefile and ``manifest.json`` of ``controller`` into ``out_dir``.

    Parameters
    ----------
    config : the validated controller configuration (model and limits of the car filled in, e.g.
        by :func:`wheelslip.setup.controller_config_for`).
    out_dir : created if missing; existing files of the same names are replaced.
    controller : ``mpc-esc`` (default), ``mpc``, ``pid-smc`` or ``pid``.
    source : provenance added to the manifest (e.g. the TOML path and the full config hash).
    gain_sets : further ``(config, label)`` whose MPC gains are compiled in as sets 1, 2, ...
        (selectable with ``wheelslip_ctrl_select_gain_set``); only ``[controller.mpc]`` may
        differ from ``config``.

    Returns the output directory.
    """
    ctx = _context(config, controller, gain_sets)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CodegenError(f"--out {out}: cannot create the directory ({err.strerror})") from None
    env = _environment()
    for fname in SOURCES:
        text = env.get_template(fname + ".j2").render(**ctx)
        (out / fname).write_text(text)
    (out / "manifest.json").write_text(json.dumps(_manifest(ctx, config, source), indent=2) + "\n")
    return out


def _manifest(ctx: dict[str, Any], cfg: ControllerConfig, source: dict[str, Any] | None):
    params = {c["cname"]: c["value"] for g in ctx["constants"] for c in g["rows"]}
    return {
        "generator": "wheelslip export-c",
        "wheelslip_version": ctx["version"],
        "controller": ctx["name"],
        "description": ctx["description"],
        "config_hash": ctx["config_hash"],
        "source": source or {},
        "sample_time": ctx["ts"],
        "parameters": params,
        "runtime_parameters": {
            "a_kappa": params["WSC_A_KAPPA"],
            "a_0": params["WSC_A_0"],
            "esc_enabled": ctx["estimator"] == "esc",
            "kappa_min": params["WSC_KAPPA_MIN"],
            "kappa_max": params["WSC_KAPPA_MAX"],
            "torque_min": params["WSC_TORQUE_MIN"],
            "torque_max": params["WSC_TORQUE_MAX"],
            "enabled": True,
            "gain_set": 0,
        },
        "gain_sets": [g["mpc"] for g in ctx["gain_sets"] if g["mpc"] is not None],
        "sizes": {
            "wheels": N_WHEELS,
            "mpc_gain": N_GAIN if ctx["use_mpc"] else 0,
            "inputs_fields": len(INPUT_FIELDS),
            "outputs_fields": len(OUTPUT_FIELDS),
            "state_fields": len(STATE_FIELDS),
            "bytes": {
                "abi": f"{platform.system()} {platform.machine()}",
                "double": struct_sizes("double"),
                "float": struct_sizes("float"),
            },
        },
        "files": [*SOURCES, "manifest.json"],
        "build": {
            "cflags": list(CFLAGS),
            "float_flags": list(FLOAT_FLAGS),
            "libraries": LIB_NAMES,
        },
        "config": cfg.model_dump(mode="json"),
    }
