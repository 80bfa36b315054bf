"""The tuned parameters: dotted configuration paths (as in sweep files) with bounds and scales.

``wheelslip tune --param controller.esc.normalised_gain=0.1:3 --param controller.mpc.N=10:2000:int
--param controller.esc.amplitude=0.002:0.01:log`` tunes any numeric configuration field. Paths are
checked by the sweep's :func:`~wheelslip.sweep.spec.check_parameter_path` (one validator for both);
the MPC's ``P``, ``Q``, ``N`` keep their short names (the default set, and old session files).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from wheelslip.errors import ConfigError, TunerError

#: Short names of the default set -> their configuration paths.
ALIASES = {"P": "controller.mpc.P", "Q": "controller.mpc.Q", "N": "controller.mpc.N"}
#: Scale suffixes of ``--param``.
SCALES = ("int", "log")


def config_path(name: str) -> str:
    """The dotted configuration path of a tuned parameter (``P`` -> ``controller.mpc.P``)."""
    return ALIASES.get(name, name)


def short_name(path: str) -> str:
    """The name a session stores: the alias for the MPC's P, Q, N, the path otherwise."""
    for k, v in ALIASES.items():
        if v == path:
            return k
    return path


@dataclass(frozen=True)
class ParamSet:
    """Names, bounds (user units), integer and log-scaled indices of the tuned parameters."""

    names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    integer: tuple[int, ...]
    log: tuple[int, ...]


def parse_param(item: str) -> tuple[str, float, float, set[str]]:
    """``PATH=LOWER:UPPER[:int][:log]`` -> (name, lower, upper, scales); TunerError otherwise."""
    from wheelslip.sweep.spec import check_parameter_path

    form = "expected PATH=LOWER:UPPER[:int][:log], e.g. controller.mpc.Q=1:1000"
    path, sep, rng = item.partition("=")
    path = path.strip()
    parts = rng.split(":")
    if not sep or not path or len(parts) < 2:
        raise TunerError(f"--param: {form}, received {item!r}")
    path = config_path(path)
    if path.split(".")[0] == "faults":
        raise TunerError(f"--param {path}: expected a configuration field (faults are sweep-only)")
    try:
        check_parameter_path(path)
    except ValueError as err:
        raise TunerError(f"--param {path}: {err}") from None
    scales = {p.strip() for p in parts[2:]}
    if not scales <= set(SCALES):
        raise TunerError(f"--param {path}: expected scales from {', '.join(SCALES)}, received "
                         f"{':'.join(parts[2:])!r}")
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise TunerError(f"--param {path}: {form}, received bounds {rng!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise TunerError(f"--param {path}: expected finite LOWER < UPPER, received {lo:g}:{hi:g}")
    if "int" in scales and (lo != round(lo) or hi != round(hi)):
        raise TunerError(f"--param {path}: an :int parameter needs integral bounds, received "
                         f"{lo:g}:{hi:g}")
    if "log" in scales and lo <= 0.0:
        raise TunerError(f"--param {path}: a :log parameter needs LOWER > 0, received {lo:g}")
    return short_name(path), lo, hi, scales


def parse_params(items: Sequence[str]) -> ParamSet:
    """The parameter set of repeated ``--param`` options (each path at most once)."""
    names: list[str] = []
    lower: list[float] = []
    upper: list[float] = []
    integer: list[int] = []
    log: list[int] = []
    for item in items:
        name, lo, hi, scales = parse_param(item)
        if name in names:
            raise TunerError(f"--param {config_path(name)}: expected each parameter once, "
                             f"received it twice")
        if "int" in scales:
            integer.append(len(names))
        if "log" in scales:
            log.append(len(names))
        names.append(name)
        lower.append(lo)
        upper.append(hi)
    return ParamSet(tuple(names), tuple(lower), tuple(upper), tuple(integer), tuple(log))


def overrides(names: Sequence[str], x: Sequence[float],
              integer: Sequence[int] = ()) -> dict[str, Any]:
    """Nested configuration overrides that put the values ``x`` at the paths of ``names``
    (integer parameters as ``int``)."""
    if len(x) != len(names):
        raise TunerError(f"candidate: expected {len(names)} values ({', '.join(names)}), "
                         f"received {len(x)}")
    out: dict[str, Any] = {}
    for i, (name, v) in enumerate(zip(names, x, strict=True)):
        v = float(v)
        if i in integer:
            if v != round(v):
                raise TunerError(f"candidate {name}: expected an integer, received {v:g}")
            v = int(round(v))
        *head, leaf = config_path(name).split(".")
        node = out
        for part in head:
            node = node.setdefault(part, {})
        node[leaf] = v
    return out


def config_value(cfg: Any, name: str) -> float:
    """The value of parameter ``name`` in a loaded configuration."""
    node = cfg
    for part in config_path(name).split("."):
        node = node[part] if isinstance(node, dict) else getattr(node, part)
    return float(node)


#: Share of each range at which the parameters are held while one is checked (an interior point
#: off the centre, so that a symmetric rule does not hide a refusal).
INTERIOR = 0.37


def _point(ps: ParamSet, frac: float) -> list[float]:
    """Every parameter at ``frac`` of its range (integer ones rounded)."""
    x = [lo + frac * (hi - lo) for lo, hi in zip(ps.lower, ps.upper, strict=True)]
    return [float(round(v)) if i in ps.integer else v for i, v in enumerate(x)]


def check_with_config(ps: ParamSet, config_file: str | None, controller: str | None = None,
                      scenarios: Sequence[str] = ()) -> None:
    """Load the configuration with the bounds and an interior point of every parameter, so a
    value the field refuses (type, range), or a controller field that does not act on
    ``controller`` (:func:`check_acting`), is a one-line error before a session is created."""
    from wheelslip.setup.config import load_config

    for frac in (0.0, INTERIOR, 1.0):
        x = _point(ps, frac)
        try:
            load_config(config_file, overrides=overrides(ps.names, x, ps.integer))
        except ConfigError as err:
            hint = "; an integer field needs :int" if "integer" in str(err) else ""
            point = dict(zip(ps.names, x, strict=True))
            raise TunerError(f"--param: the configuration refuses {point} ({err}{hint})") from None
    check_acting(ps, config_file, controller, scenarios)


def check_acting(ps: ParamSet, config_file: str | None, controller: str | None = None,
                 scenarios: Sequence[str] = ()) -> None:
    """Refuse a controller parameter that does not change the run: with the others at an
    interior point, its two bounds give the same motor torque, sample for sample, on every
    tuned scenario (same noise seed). Tuning it would compare runs that differ by nothing, e.g.
    ``controller.esc.gain`` while ``controller.esc.normalised_gain`` > 0 replaces it."""
    from wheelslip.setup.config import load_config
    from wheelslip.sim.runner import simulate
    from wheelslip.tune.defaults import DEFAULT_CONTROLLER, DEFAULT_SCENARIO

    name = controller or DEFAULT_CONTROLLER
    scen = tuple(scenarios) or (DEFAULT_SCENARIO,)
    mid = _point(ps, INTERIOR)
    for i, p in enumerate(ps.names):
        if not config_path(p).startswith("controller."):
            continue
        runs = []
        for bound in (ps.lower[i], ps.upper[i]):
            x = [*mid[:i], bound, *mid[i + 1:]]
            cfg = load_config(config_file, overrides=overrides(ps.names, x, ps.integer))
            runs.append([simulate(s, controller=name, config=cfg, seed=0)["motor_torque_cmd"]
                         for s in scen])
        if all(np.array_equal(a, b) for a, b in zip(*runs, strict=True)):
            raise TunerError(f"--param {config_path(p)}: has no effect on {name} in "
                             f"{', '.join(scen)} (its bounds {ps.lower[i]:g} and "
                             f"{ps.upper[i]:g} give the same run); tune a field that acts, or "
                             f"set the one that switches it on")


def start_point(config_file: str | None, names: Sequence[str], lower: Sequence[float],
                upper: Sequence[float], integer: Sequence[int] = ()
                ) -> tuple[tuple[float, ...] | None, str]:
    """The values ``config_file``'s runs take for ``names`` (a controller field as the car's
    controller is made: derived from the car unless set), and what was found: ``(None, why)``
    when one is missing, off its bounds or, for an integer parameter, not integral (the
    tuning then starts from its design alone)."""
    from wheelslip.setup.config import load_config
    from wheelslip.setup.resolve import controller_config_for, motor_setups, tire_for

    cfg = load_config(config_file)
    if cfg.vehicle.drivetrain.layout == "rear-axle-lsd":
        resolved: dict[str, Any] = {"": controller_config_for(cfg)}
    else:  # a stack per motor, each made (and derived) for its own motor's car
        resolved = {m.view.name: m.controller for m in motor_setups(cfg, tire_for(cfg), None)}
    x = []
    for i, name in enumerate(names):
        path = config_path(name)
        try:
            per = {k: (config_value(c, path.split(".", 1)[1]) if path.startswith("controller.")
                       else config_value(cfg, path)) for k, c in resolved.items()}
        except (AttributeError, KeyError, TypeError, ValueError):
            return None, f"{path} has no value in the configuration"
        if len(set(per.values())) > 1:
            return None, f"{path} differs per motor (" + ", ".join(
                f"{k} {v:g}" for k, v in per.items()) + "): one value cannot start from them all"
        v = next(iter(per.values()))
        if not (lower[i] <= v <= upper[i]) or (i in integer and v != round(v)):
            return None, f"{path} = {v:g} is off its range {lower[i]:g}..{upper[i]:g}"
        x.append(v)
    return tuple(x), "the configuration's values: " + ", ".join(
        f"{short_name(config_path(n))} {v:g}" for n, v in zip(names, x, strict=True))
