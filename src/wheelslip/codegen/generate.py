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

import hashlib
import json
import math
import platform
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..config import config_hash
from ..control import supervisor as _sup
from ..control.config import ControllerConfig
from ..control.diagnosis import FAULTS
from ..control.esc import ESCParams
from ..control.mpc import MPCParams
from ..control.multi import shared_speed
from ..control.params import c_constants
from ..control.params import doc as param_doc
from ..control.sliding_mode import SMCParams
from ..control.speed import SpeedParams
from ..control.stack import (
    CONTROLLER_NAMES,
    EST_ESC,
    EST_SMC,
    ControllerParams,
    StackParams,
    StackState,
    controller_params,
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

if TYPE_CHECKING:
    import jinja2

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
    """The templates' environment (jinja2 imported here: a run of a cached library needs
    neither it nor the templates)."""
    import jinja2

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


_Row = tuple[str, float | int | str, str]  #: (C name, value or path into StackParams, comment)


class _Rows:
    """The rows ``(C name, path, comment)`` of the parameter fields declared as C constants
    (:mod:`wheelslip.control.params`), each field once: ``take("esc", "prior")`` gives that field's
    row, ``take("esc")`` the rows of the block's fields not taken yet, in declaration order."""

    def __init__(self, p: StackParams) -> None:
        self.p = p
        self.taken: set[str] = set()

    def take(self, block: str, *names: str) -> list[_Row]:
        obj = getattr(self.p, block) if block else self.p
        declared = {f.name: (c, f) for c, f in c_constants(type(obj))}
        rows: list[_Row] = []
        for name in names or declared:
            path = f"{block}.{name}" if block else name
            if path in self.taken:
                continue
            if name not in declared:
                raise CodegenError(f"{type(obj).__name__}.{name}: not declared as a C constant")
            c, f = declared[name]
            self.taken.add(path)
            rows.append((c, path, param_doc(f)))
        return rows


def _constants(
    cp: ControllerParams,
) -> tuple[list[dict[str, Any]], dict[tuple[type, str], str]]:
    """Groups of ``{cname, value, literal, comment}``: every number the C code uses, and the
    binding ``(parameter class, field) -> WSC_ name`` of the rows given as a path into
    :class:`~wheelslip.control.stack.StackParams` (``"esc.b0"``), which the translator uses.
    The parameters' rows come from their declarations (:class:`_Rows`); the others are listed
    here: V_EPS, the slip search range's defaults and the MPC's delay-line gains."""
    p = _stack(cp)
    est = p.estimator
    lo, hi, init = ((p.smc.kappa_min, p.smc.kappa_max, p.smc.kappa_init) if est == EST_SMC
                    else (p.esc.kappa_min, p.esc.kappa_max, p.esc.prior))
    take = _Rows(p).take
    groups: list[tuple[str, list[_Row]]] = [
        ("supervisor and slip estimation", [
            *take("sup", "Ts"),
            ("V_EPS", V_EPS, "smallest speed in slip denominators (m/s)"),
            *take("sup"),
            *take("pid", "v_low"),
        ]),
        ("input plausibility (a finite value beyond these takes the bad-input path)",
         take("plaus")),
        ("sensor fault detection and diagnosis (the cross-checks of wheelslip.control.diagnosis)",
         take("diag")),
        ("speed estimator (Kalman filter of a_x and the plausible wheel speeds)", take("speed")),
        ("stability layer", take("stab")),
        ("defaults of the run-time parameters (setters)", [
            *take("", "a_kappa", "a_0"),
            ("KAPPA_MIN", lo, "lower end of the slip search range (-)"),
            ("KAPPA_MAX", hi, "upper end of the slip search range (-)"),
            ("KAPPA_INIT", init, "initial estimate of the slip search (-)"),
            *take("esc", "prior"),
            *take("smc", "kappa_init"),
        ]),
    ]
    if est == EST_ESC:
        groups.append(("extremum seeking: 2nd-order Butterworth high-pass biquads, integrator",
                       take("esc")))
    elif est == EST_SMC:
        groups.append(("sliding-mode optimal-slip search", take("smc")))
    else:
        groups.append(("fixed slip reference", take("", "kappa_fixed")))
    if p.use_mpc:
        m = p.mpc
        assert m is not None  # compile_params builds it whenever use_mpc
        groups.append((f"MPC gain K (Riccati, N = {cp.config.mpc.N}), du = -K (x - x_r)", [
            *take("mpc", "k0", "k1", "k2", "k3", "k4", "kt"),
            *((f"MPC_KZ{j}", m.kz[j], f"on du(k-{j + 1}) in the delay line (-)")
              for j in range(m.d)),
            *take("mpc"),
        ]))
    else:
        groups.append(("PID on the mean rear slip, back-calculation anti-windup", take("pid")))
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


#: Constants the run-time-parameter build (:class:`RuntimeParams`) keeps at compile time: the
#: MPC gain table's dimensions (the delay line's and the preview's lengths) and the module
#: constants the translator writes by name (:data:`C_NAMES`). With the controller's blocks they
#: are the library's structure; every other constant is a run-time field.
STRUCTURAL = frozenset({"WSC_MPC_D", "WSC_MPC_N_PREVIEW",
                        *(v for v in C_NAMES.values() if v.startswith("WSC_"))})
INT32_MAX = 2**31 - 1


def param_kind(row: dict[str, Any]) -> str:
    """How the run-time-parameter build holds a row of :func:`_constants`: ``structural``
    (a ``#define``, as in the export), ``int`` (an ``int32_t`` field) or ``real`` (``ws_real``)."""
    if row["cname"] in STRUCTURAL:
        return "structural"
    return "int" if isinstance(row["value"], int) else "real"


#: Marks the run-time-parameter build in its cache key (its flags are the export's).
RUNTIME_VARIANT = "runtime-params"


@dataclass(frozen=True)
class RuntimeParams:
    """One configuration's constants as the run-time-parameter build of the C holds them.

    The exported C writes every constant as a ``#define``; the simulator's cached library
    (:func:`generate_runtime`) reads the non-structural ones from ``s->prm``, a
    ``wheelslip_ctrl_params`` struct at the end of the state, filled from :attr:`values` before
    ``wheelslip_ctrl_init`` (:func:`wheelslip.codegen.loader.params_struct`). The values are the
    rows of :func:`_constants` (ints as ``int32_t``, the others as doubles), then the MPC gain
    row of the configuration. :meth:`structure` is what the library's code depends on.
    """

    controller: str
    fields: tuple[tuple[str, str], ...]  #: (field of wheelslip_ctrl_params, "int" | "real")
    values: tuple[float | int, ...]  #: one per field
    structural: tuple[tuple[str, str], ...]  #: (WSC_ name, C literal) of the compile-time rows
    gain_row: int  #: length of the MPC gain row (0: a PID controller, no table)
    gains: tuple[float, ...]  #: the exported configuration's gain row (gain set 0)
    #: (parameter, value) of the speed estimator's folded parameters not at their default
    folded: tuple[tuple[str, int], ...] = ()

    def structure(self) -> dict[str, Any]:
        """The library's code as data: equal for two configurations iff they can share it."""
        out = {"controller": self.controller, "fields": [list(f) for f in self.fields],
               "structural": [list(r) for r in self.structural], "gain_row": self.gain_row}
        if self.folded:  # (absent at the defaults: the cached libraries stay the same)
            out["folded"] = [list(r) for r in self.folded]
        return out

    def cache_key(self, stamp: Sequence[str]) -> str:
        """The cache key of the library of this structure: the SHA-256 of the variant
        (:data:`RUNTIME_VARIANT`), :meth:`structure` and ``stamp`` (what else the library
        depends on: the compiler, its flags, the sources' digest), 24 hex digits."""
        h = hashlib.sha256()
        for part in (RUNTIME_VARIANT, json.dumps(self.structure(), sort_keys=True), *stamp):
            h.update(part.encode())
            h.update(b"\0")
        return h.hexdigest()[:24]

    def defines(self, constants: list[dict[str, Any]]) -> list[dict[str, Any]]:
        """The groups of :func:`_constants` with each run-time row's literal ``(s->prm.NAME)``."""
        return [{"title": g["title"].split(" (")[0], "rows": [  # (a title may name a value)
            r if param_kind(r) == "structural" else {**r, "literal": f"(s->prm.{_field(r)})"}
            for r in g["rows"]]} for g in constants]


def _field(row: dict[str, Any]) -> str:
    return row["cname"].removeprefix("WSC_")


def runtime_params(cp: ControllerParams) -> RuntimeParams:
    """The :class:`RuntimeParams` of the compiled controller ``cp`` (CodegenError for parameters
    the export refuses, as :func:`generate` does)."""
    p = _checked(cp)
    constants, _ = _constants(cp)
    fields, values, structural = [], [], []
    for g in constants:
        for r in g["rows"]:
            kind = param_kind(r)
            if kind == "structural":
                structural.append((r["cname"], r["literal"]))
                continue
            if kind == "int" and abs(r["value"]) > INT32_MAX:
                raise CodegenError(f"parameter {r['cname']}: {r['value']} does not fit the C "
                                   "library's int32_t")
            fields.append((_field(r), kind))
            values.append(r["value"])
    gains = _gain_row(p.mpc) if p.use_mpc and p.mpc is not None else []
    folded = tuple((f"speed.{k}", 1) for k in ("front_driven", "ground") if getattr(p.speed, k))
    return RuntimeParams(cp.name, tuple(fields), tuple(values), tuple(structural),
                         len(gains), tuple(gains), folded)


@dataclass(frozen=True)
class RuntimeBuild:
    """The run-time-parameter build of one compiled controller, described once: its
    parameters (:class:`RuntimeParams`), the cache key of its structure
    (:meth:`RuntimeParams.cache_key`), and its sources, written on demand (:meth:`write`)."""

    cp: ControllerParams
    params: RuntimeParams
    key: str

    def write(self, out_dir: str | Path) -> None:
        """Write the build's sources and manifest into ``out_dir`` (:func:`generate_runtime`)."""
        _write_runtime(self.cp, self.params, out_dir, self.key)


def runtime_build(cp: ControllerParams, stamp: Sequence[str]) -> RuntimeBuild:
    """The :class:`RuntimeBuild` of ``cp``, keyed with ``stamp``
    (:meth:`RuntimeParams.cache_key`);
    CodegenError for parameters the export refuses."""
    rp = runtime_params(cp)
    return RuntimeBuild(cp, rp, rp.cache_key(stamp))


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


def static_params(p: StackParams) -> dict[tuple[type, str], Any]:
    """The parameters folded at generation time: the blocks in use (which estimator, MPC or
    PID) and the speed estimator's wheels and sensors (the library's code depends on them)."""
    return {(StackParams, "use_mpc"): p.use_mpc, (StackParams, "estimator"): p.estimator,
            (SpeedParams, "front_driven"): p.speed.front_driven,
            (SpeedParams, "ground"): p.speed.ground}


def target_for(p: StackParams, binding: dict[tuple[type, str], str],
               params_in_state: bool = False) -> Target:
    """The translator's target for one export: constants, run-time fields, static layout
    (``params_in_state``: the constants are fields of ``s->prm``, :class:`RuntimeParams`)."""
    return Target(
        states=_state_target(),
        params={**binding, **RUNTIME_BINDING, **_preview_binding(p)},
        static=static_params(p),
        names=C_NAMES,
        preprocessor={"FLOAT_BUILD": "WHEELSLIP_FLOAT"},
        params_in_state=params_in_state,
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


def step_source(target: Target) -> str:
    """The C of :func:`~wheelslip.control.stack.stack_step` and the functions it calls, for the
    export whose translator's target is ``target`` (:func:`target_for`: only its blocks),
    translated from the Python source."""
    tr = Translator(target)
    tr.function(stack_step)
    if shares_speed(target):
        tr.function(shared_speed)
    return tr.source()


def shares_speed(target: Target) -> bool:
    """Whether the export also holds ``wheelslip_ctrl_speed`` (:func:`~wheelslip.control.multi.
    shared_speed`): the speed estimator of a car whose every wheel can be driven, which the
    coordinator of a car with more than one motor runs once for all its stacks."""
    return bool(target.static.get((SpeedParams, "front_driven")))


def _gain_row(m: MPCParams) -> list[float]:
    """One row of the MPC gain table: ``k0..k4, kt, kz0..kz(d-1)``, the ramp preview."""
    return [m.k0, m.k1, m.k2, m.k3, m.k4, m.kt, *m.kz[: m.d], *m.preview]


def _gain_sets(cp: ControllerParams,
               extra: Sequence[tuple[ControllerParams, str]]) -> list[dict[str, Any]]:
    """Rows ``k0..k4, kt, kz0..`` of the MPC gain sets: the exported controller's, then each
    extra ``(parameters, label)``'s, whose actuator model must match (only P, Q, R, N may
    differ)."""
    p = _stack(cp)
    if not p.use_mpc or p.mpc is None:
        if extra:
            raise CodegenError(f"--gain-set: controller {cp.name} has no MPC gains to select")
        return [{"label": "PID: no MPC gains", "literals": ["WS_C(0.0)"] * 6, "values": [],
                 "mpc": None}]
    rows = []
    for c, label in ((cp, "the exported configuration"), *extra):
        q = _stack(c)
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
        vals = _gain_row(m)
        mp = c.config.mpc
        rows.append({"label": f"P={mp.P} Q={mp.Q} R={mp.R} N={mp.N}, {label}",
                     "literals": [c_real(v) for v in vals], "values": vals,
                     "mpc": {"P": mp.P, "Q": mp.Q, "R": mp.R, "N": mp.N, "source": label}})
    return rows


def compiled(cfg: ControllerConfig, name: str) -> ControllerParams:
    """:func:`~wheelslip.control.stack.controller_params` of an exported controller (CodegenError
    for another name or a configuration that is no ControllerConfig)."""
    if name not in TARGETS:
        raise CodegenError(f"controller: expected one of {', '.join(TARGETS)}, got {name!r}")
    if not isinstance(cfg, ControllerConfig):
        raise CodegenError(f"config: expected a ControllerConfig, got {type(cfg).__name__}")
    return controller_params(name, cfg)


def _stack(cp: ControllerParams) -> StackParams:
    """The stack's parameters of ``cp`` (CodegenError for a controller with nothing to export)."""
    if cp.name not in TARGETS or not isinstance(cp.params, StackParams):
        raise CodegenError(f"controller: expected one of {', '.join(TARGETS)}, got {cp.name!r}")
    return cp.params


def _checked(cp: ControllerParams) -> StackParams:
    """The stack's parameters of ``cp``, refusing what the C cannot export: an ESC delay the
    C cannot count (:func:`c_samples_until`; the compiled count is then INT32_MAX)."""
    p = _stack(cp)
    if p.estimator == EST_ESC and p.esc.delay_samples == INT32_MAX:
        raise CodegenError(
            f"esc.activation_delay: expected a finite delay of at most {_sup.MAX_DELAY_SAMPLES} "
            f"samples for the C export, got {cp.config.esc.activation_delay} s"
        )
    return p


def _context(cp: ControllerParams, stamp: str,
             gain_sets: Sequence[tuple[ControllerParams, str]] = (),
             runtime: RuntimeParams | None = None) -> dict[str, Any]:
    """The templates' context of ``cp`` (``stamp``: its ``wheelslip_ctrl_config_hash()``; the
    run-time-parameter build of ``runtime`` if given)."""
    p = _checked(cp)
    name = cp.name
    constants, binding = _constants(cp)
    gains = _gain_sets(cp, gain_sets)
    if runtime is not None:
        constants = runtime.defines(constants)
    target = target_for(p, binding, params_in_state=runtime is not None)
    check_state_layout(target)
    est = {EST_ESC: "esc", EST_SMC: "smc"}.get(p.estimator, "fixed")
    search = p.smc if p.estimator == EST_SMC else p.esc
    blocks = ["MPC" if p.use_mpc else "PID", {"esc": "ESC", "smc": "SMC"}.get(est, "fixed ref")]
    step_functions = step_source(target)
    resets, inits = reset_lines(target), reset_lines(target, kept=True)
    return {
        "name": name,
        "description": DESCRIPTIONS[name],
        "version": __version__,
        "config_hash": stamp,
        "runtime": runtime,
        "use_mpc": p.use_mpc,
        "mpc_d": p.mpc.d if p.use_mpc and p.mpc is not None else 0,
        "mpc_row": (6 + p.mpc.d + p.mpc.n_preview) if p.use_mpc and p.mpc is not None else 6,
        "mpc_max_delay": MPC_MAX_DELAY,
        "estimator": est,
        "blocks": blocks,
        "constants": constants,
        "step_functions": step_functions,
        "shared_speed": shares_speed(target),
        "reset_lines": resets,
        "init_lines": inits,
        "gain_sets": gains,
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
        "kappa_init": p.smc.kappa_init if p.estimator == EST_SMC else p.esc.prior,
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
    cp = compiled(config, controller)
    ctx = _context(cp, config_hash(cp.config),
                   [(compiled(c, controller), label) for c, label in gain_sets])
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CodegenError(f"--out {out}: cannot create the directory ({err.strerror})") from None
    env = _environment()
    for fname in SOURCES:
        text = env.get_template(fname + ".j2").render(**ctx)
        (out / fname).write_text(text)
    (out / "manifest.json").write_text(json.dumps(_manifest(ctx, cp.config, source), indent=2)
                                       + "\n")
    return out


#: The files of the run-time-parameter build (the library alone: no smoke test, no Makefile).
RUNTIME_SOURCES = ("wheelslip_ctrl.h", "wheelslip_ctrl.c", "wheelslip_bench.c")


def generate_runtime(cp: ControllerParams, out_dir: str | Path, *, key: str) -> RuntimeParams:
    """Write the run-time-parameter build of the compiled controller ``cp`` into ``out_dir``:
    the C of
    :func:`generate` with every non-structural constant read from ``s->prm``
    (:class:`RuntimeParams`), so one library serves every configuration of its
    :meth:`~RuntimeParams.structure`; ``key`` (the simulator's cache key of that structure) is
    its ``wheelslip_ctrl_config_hash()``. The text depends on the structure only (tested).
    Returns ``cp``'s library parameters; ``manifest.json`` holds the layout for the loader."""
    rp = runtime_params(cp)
    _write_runtime(cp, rp, out_dir, key)
    return rp


def _write_runtime(cp: ControllerParams, rp: RuntimeParams, out_dir: str | Path,
                   key: str) -> None:
    structure = rp.structure()
    ctx = _context(cp, key, (), rp)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    env = _environment()
    for fname in RUNTIME_SOURCES:
        (out / fname).write_text(env.get_template(fname + ".j2").render(**ctx))
    manifest = {
        "generator": "wheelslip simulator (run-time parameters)",
        "wheelslip_version": __version__,
        "controller": cp.name,
        "config_hash": key,
        "structure": structure,
        "files": [*RUNTIME_SOURCES, "manifest.json"],
        "build": {"cflags": list(CFLAGS), "libraries": {"double": LIB_NAMES["double"]}},
    }
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")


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
