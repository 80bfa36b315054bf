"""The docstring examples of src/ run and give what they show (``--doctest-modules`` on src,
restricted to the modules that have examples, so no other module is imported for it)."""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

import wheelslip

SRC = Path(wheelslip.__file__).resolve().parent


def _modules_with_examples() -> list[str]:
    out = []
    for p in sorted(SRC.rglob("*.py")):
        if ">>> " in p.read_text(encoding="utf-8"):
            rel = p.relative_to(SRC.parent).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            out.append(".".join(parts))
    return out


MODULES = _modules_with_examples()


def test_the_front_door_and_the_rules_have_examples():
    assert {"wheelslip", "wheelslip.rules", "wheelslip.save"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                          verbose=False)
    assert res.attempted > 0, f"{name}: no example ran"
    assert res.failed == 0, f"{name}: {res.failed} of {res.attempted} examples failed"
