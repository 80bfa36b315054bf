"""Generation: render the C99 sources of one controller of the stack from Jinja2 templates.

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

from .. import __version__
from ..config import config_hash
from ..control.config import ControllerConfig
from ..control.stack import CONTROLLER_NAMES, EST_ESC, EST_SMC, StackParams, compile_params
from ..control.supervisor import MODE_NAMES
from ..errors import CodegenError
from ..slip import V_EPS
from .layout import (
    INPUT_FIELDS,
    MPC_MAX_DELAY,
    N_GAIN,
    N_WHEELS,
    OUTPUT_FIELDS,
    STATE_FIELDS,
    struct_sizes,
)

#: Controllers that can be exported (``none`` has no logic to export).
TARGETS = tuple(n for n in CONTROLLER_NAMES if n != "none")
DESCRIPTIONS = {
    "mpc-esc": "MPC gain law + extremum seeking + lateral map + supervisor",
    "mpc": "MPC gain law with a fixed slip reference + lateral map + supervisor",
    "pid-smc": "PID + sliding-mode optimal-slip search + lateral map + supervisor (baseline)",
    "pid": "PID with a fixed slip reference + lateral map + supervisor",
}

#: Compiler flags of every build: the issue's strict C99 set, optimisation, and no FMA contraction
#: (an FMA rounds once where Python rounds twice, which breaks the 1e-9 N m equality).
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-ffp-contract=off")
#: Added for the float build; -Wdouble-promotion proves that no double arithmetic is left in it.
FLOAT_FLAGS = ("-DWHEELSLIP_FLOAT", "-Wdouble-promotion")
SHARED_FLAGS = ("-shared", "-fPIC")
LIB_NAMES = {"double": "libwheelslip_ctrl.so", "float": "libwheelslip_ctrl_float.so"}
SOURCES = ("wheelslip_ctrl.h", "wheelslip_ctrl.c", "main.c", "wheelslip_bench.c", "Makefile")


def c_real(value: float) -> str:
    """A ``ws_real`` literal with the exact double value: ``WS_C(0.33)``, ``(-WS_C(400.0))``."""
    v = float(value)
    if not math.isfinite(v):
        raise CodegenError(f"C literal: expected a finite value, got {v!r}")
    text = repr(abs(v))
    return f"(-WS_C({text}))" if math.copysign(1.0, v) < 0 else f"WS_C({text})"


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


#: Longest activation delay turned into a sample count (the count is found by summation).
MAX_DELAY_SAMPLES = 10_000_000


def delay_samples(delay: float, ts: float) -> int:
    """The number of active samples after which Python's ``t_active >= delay`` holds.

    Python adds ``Ts`` to ``t_active`` once per active sample (from 0), so the rule holds from
    the first ``n`` whose double sum ``fl(fl(0 + Ts) + Ts) ...`` reaches ``delay``. Found here by
    the same summation, it lets the C code count samples (an int) and decide exactly as Python
    does, in the double and in the float build alike.
    """
    if not math.isfinite(delay) or delay / ts > MAX_DELAY_SAMPLES:
        raise CodegenError(
            f"esc.activation_delay: expected a finite delay of at most {MAX_DELAY_SAMPLES} "
            f"samples for the C export, got {delay} s"
        )
    t, n = 0.0, 0
    while not t >= delay:
        t += ts
        n += 1
    return n


def _constants(p: StackParams, cfg: ControllerConfig) -> list[dict[str, Any]]:
    """Groups of ``{cname, value, literal, comment}``: every number the C code uses."""
    sp = p.sup
    est = p.estimator
    search = cfg.esc if est != EST_SMC else cfg.smc
    groups: list[tuple[str, list[tuple[str, float | int, str]]]] = [
        ("supervisor and slip estimation", [
            ("TS", sp.Ts, "sample time (s)"),
            ("RADIUS", sp.radius, "fixed rear wheel radius (m)"),
            ("V_EPS", V_EPS, "smallest speed in slip denominators (m/s)"),
            ("V_MIN", sp.v_min, "no slip control below this vx_est (m/s)"),
            ("DEADBAND", sp.deadband, "|request| below this is neutral (N m)"),
            ("HOLD_SAMPLES", sp.hold_samples, "samples the torque is held on bad input"),
            ("TORQUE_MIN", sp.torque_min, "most negative torque (N m)"),
            ("TORQUE_MAX", sp.torque_max, "largest torque (N m)"),
            ("DU_MAX", sp.du_max, "rate limit per sample (N m)"),
            ("COUNTER", sp.counter, "drive torque allowed against the hydraulic brakes (N m)"),
            ("LEAD", sp.lead, "predictive activation: slip extrapolated this many samples"),
            ("LEAD_V_MIN", sp.lead_v_min, "no predicted activation below this speed (m/s)"),
            ("HANDOVER_SAMPLES", delay_samples(sp.handover, sp.Ts),
             "output held to the request for this many samples after a start"),
        ]),
        ("speed estimator (Kalman filter of a_x and the plausible wheel speeds)", [
            ("SPEED_ON", int(p.speed.on), "1: estimate vx; 0: the front-wheel speed"),
            ("SPEED_TS", p.speed.Ts, "sample time (s)"),
            ("SPEED_RADIUS", p.speed.radius, "fixed wheel radius (m)"),
            ("SPEED_Q", p.speed.q, "process variance per sample (m^2/s^2)"),
            ("SPEED_R", p.speed.r, "wheel-speed variance (m^2/s^2)"),
            ("SPEED_FREE_TORQUE", p.speed.free_torque, "rear wheels trusted below (N m)"),
            ("SPEED_GATE2", p.speed.gate2, "innovation gate squared (-)"),
            ("SPEED_TOL2", p.speed.tol2, "relative gate tolerance squared (-)"),
            ("SPEED_RECOVER_SAMPLES", p.speed.recover_samples, "gated samples before restart"),
        ]),
        ("stability layer", [
            ("STAB_ON", int(p.stab.on), "1: the layer caps the torque"),
            ("STAB_TS", p.stab.Ts, "sample time (s)"),
            ("STAB_WHEELBASE", p.stab.wheelbase, "wheelbase L (m)"),
            ("STAB_CG_TO_REAR", p.stab.cg_to_rear, "CoG to rear axle b (m)"),
            ("STAB_UNDERSTEER", p.stab.understeer, "understeer gradient K_us (rad s^2/m)"),
            ("STAB_V_MIN", p.stab.v_min, "layer inactive below this speed (m/s)"),
            ("STAB_LEAK", p.stab.leak, "Ts / tau of the sideslip integrator (-)"),
            ("STAB_LAG", p.stab.lag, "Ts / tau of the yaw-rate reference (-)"),
            ("STAB_YAW_TOL", p.stab.yaw_tol, "tolerated oversteer yaw rate (rad/s)"),
            ("STAB_ALPHA_MAX", p.stab.alpha_max, "tolerated rear slip angle (rad)"),
            ("STAB_KAPPA_MAX", p.stab.kappa_max, "tolerated rear slip magnitude (-)"),
            ("STAB_CUT_GAIN", p.stab.cut_gain, "torque fraction cut per unit excess (-)"),
            ("STAB_RECOVER", p.stab.recover, "torque scale given back per sample (-)"),
        ]),
        ("defaults of the run-time parameters (setters)", [
            ("A_KAPPA", p.a_kappa, "lateral map: reduction starts (m/s^2)"),
            ("A_0", p.a_0, "lateral map: reference reaches 0 (m/s^2)"),
            ("KAPPA_MIN", search.kappa_min, "lower end of the slip search range (-)"),
            ("KAPPA_MAX", search.kappa_max, "upper end of the slip search range (-)"),
            ("KAPPA_INIT", search.kappa_init, "initial estimate of the slip search (-)"),
            ("ESC_KAPPA_INIT", cfg.esc.kappa_init, "ESC estimate after reset (-)"),
            ("SMC_KAPPA_INIT", p.smc.kappa_init, "SMC estimate after reset (-)"),
        ]),
    ]
    if est == EST_ESC:
        e = p.esc
        groups.append(("extremum seeking: 2nd-order Butterworth high-pass biquads, integrator", [
            ("ESC_TS", e.Ts, "sample time (s)"),
            ("ESC_DPHASE", e.dphase, "perturbation phase step omega_p Ts (rad)"),
            ("ESC_AMPLITUDE", e.amplitude, "perturbation amplitude (-)"),
            ("ESC_GAIN", e.gain, "integrator gain"),
            ("ESC_B0", e.b0, "high-pass numerator b0"),
            ("ESC_B1", e.b1, "high-pass numerator b1"),
            ("ESC_B2", e.b2, "high-pass numerator b2"),
            ("ESC_A1", e.a1, "high-pass denominator a1 (a0 = 1)"),
            ("ESC_A2", e.a2, "high-pass denominator a2"),
            ("ESC_DELAY", p.esc_delay, "ESC runs after control is active for (s)"),
            ("ESC_DELAY_SAMPLES", delay_samples(p.esc_delay, sp.Ts),
             "first n with (((0 + Ts) + Ts) ... n times) >= ESC_DELAY in double"),
            ("ESC_AY", p.esc_ay, "ESC off above this |a_y| (m/s^2)"),
            ("ESC_BRAKE", p.esc_brake, "ESC off above this brake pedal (-)"),
            ("ESC_SYMMETRIC", int(e.symmetric), "1: estimates in ISO slip"),
            ("ESC_COUPLING", e.coupling, "share of an update given to the other direction (-)"),
            ("ESC_ROBUST", int(e.robust), "1: gate, rate limit, bound fallback"),
            ("ESC_GATE_K", e.gate_k, "|H(kappa)| above this rejects the sample (-)"),
            ("ESC_GATE_A2", e.gate_a2, "H(a_x)^2 above this x its mean square rejects (-)"),
            ("ESC_FLOOR2", e.floor2, "smallest mean square of H(a_x) in the gate (m^2/s^4)"),
            ("ESC_MS_RATE", e.ms_rate, "Ts / tau of the mean square of H(a_x) (-)"),
            ("ESC_HOLD_SAMPLES", e.hold_samples, "samples rejected after a gate violation"),
            ("ESC_DK_MAX", e.dk_max, "largest change of the estimate per sample (-)"),
            ("ESC_BOUND_SAMPLES", e.bound_samples, "samples at a bound before the fallback"),
            ("TWO_PI", 2.0 * math.pi, "2 pi"),
        ]))
    elif est == EST_SMC:
        s = p.smc
        groups.append(("sliding-mode optimal-slip search", [
            ("SMC_TS", s.Ts, "sample time (s)"),
            ("SMC_U0", s.U0, "reference slip rate (1/s)"),
            ("SMC_PI_OVER_ALPHA", s.pi_over_alpha, "pi / surface spacing (s^2/m)"),
            ("SMC_RHO_RATE", s.rho_rate, "ramp rate of rho (m/s^3)"),
        ]))
    else:
        groups.append(("fixed slip reference", [
            ("KAPPA_FIXED", p.kappa_fixed, "slip reference magnitude (-)"),
        ]))
    if p.use_mpc:
        m = p.mpc
        assert m is not None  # compile_params builds it whenever use_mpc
        groups.append((f"MPC gain K (Riccati, N = {cfg.mpc.N}), du = -K (x - x_r)", [
            ("MPC_K0", m.k0, "on d omega_L (N m s/rad)"),
            ("MPC_K1", m.k1, "on d omega_R (N m s/rad)"),
            ("MPC_K2", m.k2, "on d v_x (N m s/m)"),
            ("MPC_K3", m.k3, "on the left slip-velocity error (N m s/m)"),
            ("MPC_K4", m.k4, "on the right slip-velocity error (N m s/m)"),
            ("MPC_RADIUS", m.radius, "wheel radius of the model (m)"),
            ("MPC_KT", m.kt, "on the torque increment at the wheels (-)"),
            *((f"MPC_KZ{j}", m.kz[j], f"on du(k-{j + 1}) in the delay line (-)")
              for j in range(m.d)),
            ("MPC_D", m.d, "actuator + measurement delay of the model (samples)"),
            ("MPC_A", m.a, "pole of the actuator lag of the model (-)"),
        ]))
    else:
        q = p.pid
        groups.append(("PID on the mean rear slip, back-calculation anti-windup", [
            ("PID_TS", q.Ts, "sample time (s)"),
            ("PID_KP", q.kp, "proportional gain (N m)"),
            ("PID_KI", q.ki, "integral gain (N m/s)"),
            ("PID_KD", q.kd, "derivative gain (N m s)"),
            ("PID_TAU_D", q.tau_d, "derivative filter time constant (s)"),
            ("PID_T_TRACK", q.t_track, "anti-windup tracking time (s)"),
        ]))
    out = []
    for title, items in groups:
        rows = []
        for name, value, comment in items:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise CodegenError(f"parameter WSC_{name}: expected a number, got {value!r}")
            if isinstance(value, float) and not math.isfinite(value):
                raise CodegenError(
                    f"parameter WSC_{name} ({comment}): expected a finite value for the C export, "
                    f"got {value!r}"
                )
            literal = str(value) if isinstance(value, int) else c_real(value)
            rows.append({"cname": f"WSC_{name}", "value": value, "literal": literal,
                         "comment": comment})  # fmt: skip
        out.append({"title": title, "rows": rows})
    return out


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
        m = compile_params(c, name).mpc
        assert m is not None
        if (m.d, m.a, m.radius) != (p.mpc.d, p.mpc.a, p.mpc.radius):
            raise CodegenError(
                f"--gain-set {label}: expected the same prediction model as the exported "
                f"configuration (delay {p.mpc.d} samples, lag pole {p.mpc.a:.6g}, radius "
                f"{p.mpc.radius:g} m), got {m.d}, {m.a:.6g}, {m.radius:g}; a gain set may "
                "change [controller.mpc] only"
            )  # fmt: skip
        vals = [m.k0, m.k1, m.k2, m.k3, m.k4, m.kt, *m.kz[: m.d]]
        mp = c.mpc
        rows.append({"label": f"P={mp.P} Q={mp.Q} R={mp.R} N={mp.N}, {label}",
                     "literals": [c_real(v) for v in vals],
                     "mpc": {"P": mp.P, "Q": mp.Q, "R": mp.R, "N": mp.N, "source": label}})
    return rows


def _context(cfg: ControllerConfig, name: str,
             gain_sets: Sequence[tuple[ControllerConfig, str]] = ()) -> dict[str, Any]:  # fmt: skip
    if name not in TARGETS:
        raise CodegenError(f"controller: expected one of {', '.join(TARGETS)}, got {name!r}")
    if not isinstance(cfg, ControllerConfig):
        raise CodegenError(f"config: expected a ControllerConfig, got {type(cfg).__name__}")
    p = compile_params(cfg, name)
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
        "mpc_max_delay": MPC_MAX_DELAY,
        "estimator": est,
        "blocks": blocks,
        "constants": _constants(p, cfg),
        "gain_sets": _gain_sets(p, cfg, name, gain_sets),
        "modes": MODE_NAMES,
        "structs": [
            {"ctype": "wheelslip_ctrl_inputs", "fields": INPUT_FIELDS,
             "comment": "one controller sample of input"},
            {"ctype": "wheelslip_ctrl_outputs", "fields": OUTPUT_FIELDS,
             "comment": "the command and its telemetry"},
            {"ctype": "wheelslip_ctrl_state", "fields": STATE_FIELDS,
             "comment": "all memory of the controller; read-only for the caller, use the setters"},
        ],  # fmt: skip
        "ts": p.sup.Ts,
        "hold_samples": p.sup.hold_samples,
        "torque_min": p.sup.torque_min,
        "torque_max": p.sup.torque_max,
        "radius": p.sup.radius,
        "kappa_init": search.kappa_init,
        "cflags": CFLAGS,
        "float_flags": FLOAT_FLAGS,
        "shared_flags": SHARED_FLAGS,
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
        by :func:`wheelslip.sim.runner.controller_config_for`).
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
