"""Scenario lookup by name: the built-in manoeuvres (:mod:`.library`), user files (:mod:`.user`)."""

from __future__ import annotations

import difflib

from ..errors import ScenarioError
from . import library  # noqa: F401  (registers the built-in scenarios)
from .scenario import _REGISTRY, Scenario, register
from .user import load_scenario_file, user_scenarios

__all__ = ["Scenario", "get_scenario", "list_scenarios", "register"]


def _all() -> dict[str, Scenario]:
    """Built-in and user manoeuvres (``WHEELSLIP_SCENARIOS``) by name; a user file may not reuse
    a built-in name."""
    users = user_scenarios()
    for name, s in users.items():
        if name in _REGISTRY:
            raise ScenarioError(f"{s.paper.removeprefix('file ')}: scenario name {name!r} is a "
                                "built-in manoeuvre; choose another name")
    return {**_REGISTRY, **users}


def get_scenario(name: str) -> Scenario:
    """Look a scenario up by name, or load a ``.toml`` file (see :mod:`.user`); unknown names
    raise ScenarioError listing close matches."""
    if name.endswith(".toml"):
        return load_scenario_file(name)
    known = _all()
    try:
        return known[name]
    except KeyError:
        close = difflib.get_close_matches(name, known, n=3)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise ScenarioError(
            f"unknown scenario {name!r}{hint} (expected one of: {', '.join(sorted(known))}, "
            "or a manoeuvre file NAME.toml)"
        ) from None


def list_scenarios() -> list[Scenario]:
    """All built-in and user scenarios, sorted by name."""
    known = _all()
    return [known[k] for k in sorted(known)]
