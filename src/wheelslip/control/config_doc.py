"""docs/configuration.md, the table of every ``[controller.*]`` field, generated from the pydantic
fields of :class:`~wheelslip.control.config.ControllerConfig` (default, range, description), so
the docs cannot drift from the code::

    python -m wheelslip.control.config_doc docs/configuration.md    # rewrite the file

``tests/structure/test_docs.py`` fails when the committed file is not this module's output.
"""

from __future__ import annotations

import sys
import typing
from pathlib import Path
from typing import Any

import annotated_types as at

from .config import ControllerConfig, Weight

_BOUNDS = ((at.Gt, "gt", ">"), (at.Ge, "ge", ">="), (at.Lt, "lt", "<"), (at.Le, "le", "<="))


def _range(info: Any) -> str:
    """The field's bounds (``> 0, < 1``), its choices for a Literal, "-" for none."""
    t = info.annotation
    if typing.get_origin(t) is typing.Literal:
        return " or ".join(f'`"{v}"`' for v in typing.get_args(t))
    if t is bool:
        return "true or false"
    if t == Weight:
        return "a number or a 2x2 matrix, positive semi-definite"
    parts = [f"{op} {getattr(m, attr)!r}" for m in info.metadata
             for cls, attr, op in _BOUNDS if isinstance(m, cls)]
    if t is int:
        parts.insert(0, "integer")
    return ", ".join(parts) or "-"


def _default(value: Any) -> str:
    if isinstance(value, bool):
        return "`true`" if value else "`false`"
    if isinstance(value, str):
        return f'`"{value}"`'
    return f"`{list(value)!r}`" if isinstance(value, tuple) else f"`{value!r}`"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def markdown() -> str:
    """The whole of docs/configuration.md."""
    out = [
        "# Controller configuration",
        "",
        "Every field of the `[controller.*]` sections of a configuration file (TOML), with its",
        "default, its range and what it does. Generated from `wheelslip/control/config.py` by",
        "`python -m wheelslip.control.config_doc docs/configuration.md`; do not edit by hand.",
        "",
        "The defaults are the package's; for a car, `[controller.model]`, the torque limits",
        "and the fields listed in docs/controllers.md (*Defaults that follow the car*) are",
        "derived from its configuration unless set (`wheelslip check-config CAR.toml` prints",
        "them). Besides each field's range, a slip search range needs `kappa_min < kappa_max`",
        "holding `kappa_init`, the torque range `torque_min < torque_max`, and the lateral map",
        "`a_kappa < a_0`.",
    ]
    for section, sinfo in ControllerConfig.model_fields.items():
        model = sinfo.annotation
        assert isinstance(model, type)
        title = (model.__doc__ or "").strip().split("\n\n")[0]
        out += ["", f"## `[controller.{section}]`", "", " ".join(title.split()), "",
                "| field | default | range | description |", "| --- | --- | --- | --- |"]
        for name, info in model.model_fields.items():
            out.append(f"| `{name}` | {_cell(_default(info.default))} | {_cell(_range(info))} | "
                       f"{_cell(info.description or '')} |")
    return "\n".join(out) + "\n"


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m wheelslip.control.config_doc FILE.md", file=sys.stderr)
        return 2
    Path(argv[0]).write_text(markdown())
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
