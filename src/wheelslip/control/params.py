"""Run-time parameter fields, each declared once: its doc (with the unit), its C constant and,
for a plain copy of a configuration field, where it comes from.

A block's parameters are a slot dataclass (``ESCParams``, ``SupervisorParams``, ...) whose fields
are declared with :func:`param`::

    C_PREFIX: ClassVar[str] = "ESC_"
    gate_slip: float = param(cfg="esc.gate_slip")       # a copy: doc from the configuration
    dk_max: float = param("largest change of the estimate per sample (-)")  # derived
    prior: float = param("ESC estimate after reset (-)", cfg="esc.kappa_init", c="ESC_KAPPA_INIT")

* the doc is the C constant's comment; without one, the configuration field's description;
* the C constant is ``WSC_`` + ``C_PREFIX`` + the field name in upper case unless ``c`` names it
  (``c=None``: no constant: a run-time field of the C struct, or a value the C does not use);
* :func:`from_config` fills every ``cfg`` field from the configuration, so a compile function
  (``esc_params``) computes only what is derived.

:func:`c_constants` lists a block's constants for :mod:`wheelslip.codegen.generate`, and
:func:`doc` is what the docs and the C comments show.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import MISSING, Field, field, fields
from typing import Any

_KEY = "param"
_AUTO = ""  #: ``c`` of a field named by the class's C_PREFIX rule


def param(doc: str = "", *, cfg: str = "", c: str | None = _AUTO, default: Any = MISSING) -> Any:
    """A run-time parameter field (see the module docstring): ``doc`` with its unit, ``cfg`` the
    ``section.field`` of :class:`~wheelslip.control.config.ControllerConfig` it copies, ``c`` its
    C constant without ``WSC_`` (default: ``C_PREFIX`` + NAME; None: none)."""
    if not doc and not cfg:
        raise TypeError("param: expected a doc or the configuration field it copies")
    return field(default=default, metadata={_KEY: (doc, cfg, c)})


def _declared(f: Field) -> tuple[str, str, str | None]:
    try:
        return f.metadata[_KEY]
    except KeyError:
        raise TypeError(f"parameter field {f.name}: expected a param() declaration") from None


def is_param(f: Field) -> bool:
    """True for a field declared with :func:`param` (a block's sub-parameters are not)."""
    return _KEY in f.metadata


def source(f: Field) -> str:
    """The ``section.field`` of the configuration that ``f`` copies ("" if derived)."""
    return _declared(f)[1]


def doc(f: Field) -> str:
    """The field's doc: its own, else the description of the configuration field it copies."""
    text, cfg, _ = _declared(f)
    if text:
        return text
    from .config import ControllerConfig  # here: config.py imports pydantic, the blocks do not

    section, name = cfg.split(".")
    model = ControllerConfig.model_fields[section].annotation
    description = model.model_fields[name].description  # type: ignore[union-attr]
    if not description:
        raise TypeError(f"parameter field {f.name}: {cfg} has no description")
    return description


def c_name(cls: type, f: Field) -> str | None:
    """The C constant of ``f`` without ``WSC_`` (None: the field is not a constant)."""
    c = _declared(f)[2]
    return getattr(cls, "C_PREFIX", "") + f.name.upper() if c == _AUTO else c


def c_constants(cls: type) -> Iterator[tuple[str, Field]]:
    """``(C name, field)`` of the fields of ``cls`` that are C constants, in declaration order."""
    for f in fields(cls):
        if is_param(f):
            name = c_name(cls, f)
            if name is not None:
                yield name, f


def from_config(cls: type, sections: Mapping[str, Any], **derived: Any) -> Any:
    """An instance of ``cls``: ``derived`` as given, every other field copied from its
    configuration field (``cfg="esc.gate_slip"`` reads ``sections["esc"].gate_slip``)."""
    values = dict(derived)
    for f in fields(cls):
        if f.name not in values and is_param(f) and source(f):
            section, name = source(f).split(".")
            values[f.name] = getattr(sections[section], name)
    return cls(**values)
