"""What the exported FMU exposes, derived from the C API (:mod:`wheelslip.codegen.layout`):
every input and output field as an FMI variable (the wheel-speed array one variable per wheel),
the run-time setters as tunable parameters, and each variable's wheelslip channel, so the
default channel map of a wheelslip FMU is the C API itself.

Value references are the positions in :func:`fmu_variables` (inputs, outputs, parameters).
Units are read from the fields' comments (``... (rad/s)``) against :data:`C_UNITS`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..codegen.layout import (
    C_DIAG_FIELD,
    ECU_CHANNELS,
    INPUT_FIELDS,
    OPTIONAL_INPUT_CHANNELS,
    OUTPUT_FIELDS,
    STATE_FIELDS,
    WHEELS,
    Field,
)

#: A unit written in the C API's comments -> (the unit's name in :data:`wheelslip.units.UNITS`,
#: its FMI name, its SI base-unit exponents for the modelDescription's UnitDefinitions).
C_UNITS: dict[str, tuple[str | None, str, dict[str, int]]] = {
    "rad/s": ("rad/s", "rad/s", {"rad": 1, "s": -1}),
    "m/s^2": ("m/s^2", "m/s2", {"m": 1, "s": -2}),
    "m/s": ("m/s", "m/s", {"m": 1, "s": -1}),
    "N m": ("N m", "N.m", {"kg": 1, "m": 2, "s": -2}),
    "rad": ("rad", "rad", {"rad": 1}),
    "m^2/s^2": (None, "m2/s2", {"m": 2, "s": -2}),
    "s": ("s", "s", {"s": 1}),
}

#: The C API's setters as FMU parameters: the setter, its arguments (the state fields it writes,
#: which name the parameters), the FMI type, and what the controller needs to have it
#: (None: every controller; "search": an optimal-slip search; "esc"; "mpc").
SETTERS: tuple[tuple[str, tuple[str, ...], str, str | None], ...] = (
    ("wheelslip_ctrl_set_lateral_map", ("a_kappa", "a_0"), "Real", None),
    ("wheelslip_ctrl_set_slip_limits", ("kappa_min", "kappa_max"), "Real", "search"),
    ("wheelslip_ctrl_set_torque_limits", ("torque_min", "torque_max"), "Real", None),
    ("wheelslip_ctrl_set_esc_enabled", ("esc_on",), "Boolean", "esc"),
    ("wheelslip_ctrl_set_enabled", ("enabled",), "Boolean", None),
    ("wheelslip_ctrl_select_gain_set", ("gain_set",), "Integer", "mpc"),
)
#: The manifest's ``runtime_parameters`` key of a parameter whose name differs from its field.
MANIFEST_KEY = {"esc_on": "esc_enabled"}


@dataclass(frozen=True)
class Variable:
    """One FMU variable.

    ``c_expr`` is its storage in the wrapper's instance ``f`` (C); ``channel`` the wheelslip
    channel it carries by default: a recorded ECU channel (:data:`ECU_CHANNELS`) for the inputs
    and the command, a diagnostic name (``ctrl_<name>`` when recorded) for the other outputs,
    None for parameters. ``unit`` is the C comment's unit (a key of :data:`C_UNITS`) or None.
    """

    name: str
    vr: int
    causality: str  #: "input", "output" or "parameter"
    type: str  #: "Real", "Integer" or "Boolean"
    c_expr: str
    description: str
    unit: str | None
    channel: str | None
    start: float | int | bool = 0


def unit_of(comment: str) -> str | None:
    """The unit in a field comment's parentheses, if it is one of :data:`C_UNITS`."""
    for u in re.findall(r"\(([^()]+)\)", comment):
        if u in C_UNITS:
            return u
    return None


def _flat(fields: tuple[Field, ...], prefix: str):
    """(name, C member, field) of each scalar of ``fields`` (an array one per wheel)."""
    for f in fields:
        if f.length:
            if f.length != len(WHEELS):
                raise ValueError(f"{f.name}: only wheel arrays are flattened, length {f.length}")
            for i, w in enumerate(WHEELS):
                yield f"{f.name}_{w}", f"{prefix}.{f.name}[{i}]", f
        else:
            yield f.name, f"{prefix}.{f.name}", f


def _diagnostic(field_name: str) -> str:
    inverse = {v: k for k, v in C_DIAG_FIELD.items()}
    return inverse.get(field_name, field_name)


def fmu_variables(setters: tuple[str, ...] | None = None,
                  runtime: dict[str, object] | None = None) -> list[Variable]:
    """Every variable of the FMU, value reference = position.

    ``setters``: the setter functions this controller supports (default: all of
    :data:`SETTERS`); ``runtime``: the manifest's ``runtime_parameters`` (start values).
    """
    out: list[Variable] = []
    inputs = list(_flat(INPUT_FIELDS, "f->in"))
    n_in = len([i for i in inputs if i[0] not in OPTIONAL_INPUT_CHANNELS])
    n_cmd = len(ECU_CHANNELS) - n_in
    if n_cmd < 1:
        raise ValueError("ECU_CHANNELS: expected the flattened inputs followed by the command")
    channels = iter(ECU_CHANNELS)
    for name, expr, f in inputs:
        ch = OPTIONAL_INPUT_CHANNELS.get(name) or next(channels)
        out.append(Variable(name, len(out), "input", "Real", expr, f.comment, unit_of(f.comment),
                            ch, 0.0))
    taken = {name for name, _, _ in inputs}
    for k, (name, expr, f) in enumerate(_flat(OUTPUT_FIELDS, "f->out")):
        name = f"{name}_out" if name in taken else name  # vx_est: the controller's own
        ch = ECU_CHANNELS[n_in + k] if k < n_cmd else _diagnostic(f.name)
        out.append(Variable(name, len(out), "output", "Real" if f.kind == "real" else "Integer",
                            expr, f.comment, unit_of(f.comment), ch, 0 if f.kind == "int" else 0.0))
    comments = {f.name: f.comment for f in STATE_FIELDS}
    runtime = runtime or {}
    for fn, args, typ, _ in SETTERS:
        if setters is not None and fn not in setters:
            continue
        for a in args:
            start = runtime.get(MANIFEST_KEY.get(a, a), 0)
            if typ == "Boolean":
                start = bool(start)
            elif typ == "Integer":
                start = int(start)  # type: ignore[call-overload]
            else:
                start = float(start)  # type: ignore[arg-type]
            out.append(Variable(a, len(out), "parameter", typ, f"f->p_{a}",
                                f"{comments[a]}; set with {fn}", unit_of(comments[a]), None,
                                start))
    return out


def supported_setters(use_mpc: bool, estimator: str) -> tuple[str, ...]:
    """The setters of :data:`SETTERS` a controller has (``estimator``: ``esc``, ``smc`` or
    ``fixed``; ``use_mpc``: MPC tracking law rather than the PID)."""
    have = {None: True, "search": estimator != "fixed", "esc": estimator == "esc",
            "mpc": use_mpc}
    return tuple(fn for fn, _, _, need in SETTERS if have[need])
