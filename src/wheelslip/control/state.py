"""The reset rule of the controller's memory, written once: a state dataclass's field defaults are
its reset values.

Two markers cover the rest: :func:`reset_from` names the block parameter a field is reset to (the
ESC's and SMC's initial estimate), and :func:`kept` marks a field that reset leaves alone (a
run-time switch such as ``ESCState.on``, set once at construction). :func:`reset_slots` applies the
rule in Python; :mod:`wheelslip.codegen.translate` reads the same fields to write the C
``wheelslip_ctrl_reset``.
"""

from __future__ import annotations

from dataclasses import MISSING, Field, field, fields, is_dataclass
from typing import Any

_RESET = "reset_from"
_KEEP = "kept"


def reset_from(param: str, default: float) -> Any:
    """A state field reset to the block parameter ``param``; ``default`` before the first reset."""
    return field(default=default, metadata={_RESET: param})


def kept(default: Any) -> Any:
    """A state field that reset leaves unchanged (initialised to ``default`` once)."""
    return field(default=default, metadata={_KEEP: True})


def is_kept(f: Field) -> bool:
    return bool(f.metadata.get(_KEEP))


def reset_param(f: Field) -> str | None:
    """The parameter name a field is reset to, None if it resets to its default."""
    return f.metadata.get(_RESET)


def default_of(f: Field) -> Any:
    """The reset value of a field without :func:`reset_from` (a fresh list for array fields)."""
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    raise TypeError(f"state field {f.name}: expected a default (its reset value)")


def reset_slots(state: Any, p: Any = None) -> None:
    """Reset the scalar and array fields of one state dataclass (not its sub-states) in place;
    ``p`` is the block's parameters (for :func:`reset_from` fields)."""
    for f in fields(state):
        if is_kept(f) or is_dataclass(getattr(state, f.name)):  # sub-states reset on their own
            continue
        src = reset_param(f)
        if src is not None:
            if p is None:
                raise TypeError(f"{type(state).__name__}.{f.name}: reset needs the parameters")
            setattr(state, f.name, getattr(p, src))
            continue
        value = default_of(f)
        if isinstance(value, list):
            getattr(state, f.name)[:] = value
        else:
            setattr(state, f.name, value)
