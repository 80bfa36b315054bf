"""The robustness set of a tuning session: perturbed runs every candidate must survive.

Besides its nominal runs (the session's manoeuvres), each candidate is simulated on a few
perturbed cars and roads: grip steps, sensor and actuator delay, a stiffer and a softer tire.
As in a sweep, the controller is configured for the perturbed car (its prediction model takes
the car's mass, delays and lag), so a perturbed run is the run a sweep of the car would make
with the candidate's values. A candidate that loses the car (``lost_control``) or
diverges in any perturbed run is infeasible: the virtual engineer labels it so, and the
interfaces propose that label to a person (C-GLISp's unknown constraint).

A perturbation sets configuration fields (``set``: dotted path -> value, as in a sweep file)
and scales others (``scale``: dotted path -> factor on the nominal car's value, e.g.
``tire.LKX``); ``road.*`` fields edit the manoeuvre's road (its friction steps are replaced
only when ``road.time_steps`` is set). It runs on every manoeuvre of the session unless it
names ``scenarios``. ``wheelslip tune --robustness FILE.toml`` reads a set::

    [run.grip-deep-drop]
    set = { "road.time_steps" = [[5.0, 0.15, 0.15], [7.0, 0.6, 0.6]] }

    [run.stiff-tire]
    scale = { "tire.LKX" = 1.6 }
    scenarios = ["paper-tuning-manoeuvre"]
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wheelslip.config import deep_merge
from wheelslip.errors import ConfigError, TunerError

#: Names ``--robustness`` takes besides a TOML file.
SET_NAMES = ("standard", "none")


def _frozen(v: Any) -> Any:
    """``v`` with lists as tuples (hashable, and equal after a JSON round trip)."""
    if isinstance(v, list | tuple):
        return tuple(_frozen(x) for x in v)
    return v


def _plain(v: Any) -> Any:
    """``v`` with tuples as lists (for TOML and the configuration)."""
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    return v


@dataclass(frozen=True)
class Perturbation:
    """One perturbed run of every candidate (on each manoeuvre it applies to).

    Attributes
    ----------
    name : str
        Label (shown, stored with the metrics).
    set : tuple of (path, value)
        Configuration fields set to a value (SI units; lists as tuples).
    scale : tuple of (path, factor)
        Numeric fields multiplied by a factor of the nominal car's value.
    scenarios : tuple of str
        Manoeuvres it runs on (any manoeuvre, the session's or others); empty: every manoeuvre
        of the session. With neither ``set`` nor ``scale`` it is the nominal car on those
        manoeuvres, skipped on the session's own (its nominal runs are those).
    """

    name: str
    set: tuple[tuple[str, Any], ...] = ()
    scale: tuple[tuple[str, float], ...] = ()
    scenarios: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "set", tuple((str(k), _frozen(v)) for k, v in self.set))
        object.__setattr__(self, "scale", tuple((str(k), float(v)) for k, v in self.scale))
        object.__setattr__(self, "scenarios", tuple(self.scenarios))

    def runs_on(self, session_scenarios: Sequence[str]) -> tuple[str, ...]:
        """The manoeuvres this run is made on in a session of ``session_scenarios``."""
        if not self.scenarios:
            return tuple(session_scenarios)
        if self.set or self.scale:
            return self.scenarios
        return tuple(sc for sc in self.scenarios if sc not in session_scenarios)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (stored in the session's meta table)."""
        d: dict[str, Any] = {"name": self.name}
        if self.set:
            d["set"] = {k: _plain(v) for k, v in self.set}
        if self.scale:
            d["scale"] = dict(self.scale)
        if self.scenarios:
            d["scenarios"] = list(self.scenarios)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "robustness") -> Perturbation:
        """The perturbation of :meth:`to_dict` (or of a TOML ``[run.NAME]`` table with the name
        added); a one-line TunerError names the bad key."""
        if not isinstance(d, Mapping):
            raise TunerError(f"{where}: expected a table with set, scale or scenarios, "
                             f"received {d!r}")
        name = d.get("name")
        if not isinstance(name, str) or not name.strip():
            raise TunerError(f"{where}.name: expected a non-empty name, received {name!r}")
        unknown = set(d) - {"name", "set", "scale", "scenarios"}
        if unknown:
            raise TunerError(f"{where}: unknown key {sorted(unknown)[0]!r} (expected set, "
                             f"scale, scenarios)")
        tables = {}
        for key in ("set", "scale"):
            try:  # a table, or the (path, value) pairs of asdict()
                tables[key] = dict(d.get(key) or {})
            except (TypeError, ValueError):
                raise TunerError(f"{where}.{key}: expected a table of dotted paths, received "
                                 f"{d.get(key)!r}") from None
        if not tables["set"] and not tables["scale"] and not d.get("scenarios"):
            raise TunerError(f"{where}: expected set, scale or scenarios (a run that changes "
                             f"nothing)")
        for path, factor in tables["scale"].items():
            if (isinstance(factor, bool) or not isinstance(factor, int | float)
                    or not (math.isfinite(factor) and factor > 0)):
                raise TunerError(f"{where}.scale.{path}: expected a factor > 0, received "
                                 f"{factor!r}")
        scen = d.get("scenarios") or ()
        if not isinstance(scen, list | tuple) or not all(isinstance(s, str) for s in scen):
            raise TunerError(f"{where}.scenarios: expected a list of manoeuvre names, received "
                             f"{scen!r}")
        p = cls(name.strip(), tuple(tables["set"].items()), tuple(tables["scale"].items()),
                tuple(scen))
        p.check_paths(where)
        return p

    def check_paths(self, where: str) -> None:
        """Refuse a path that names no configuration field (one line, naming it)."""
        from wheelslip.sweep.spec import check_parameter_path

        for kind, items in (("set", self.set), ("scale", self.scale)):
            for path, _ in items:
                if path.split(".")[0] == "faults":
                    raise TunerError(f"{where}.{kind}.{path}: expected a configuration field "
                                     f"(faults are sweep-only)")
                try:
                    check_parameter_path(path)
                except ValueError as err:
                    raise TunerError(f"{where}.{kind}.{path}: {err}") from None
        for sc in self.scenarios:
            from wheelslip.scenarios import get_scenario

            try:
                get_scenario(sc)
            except Exception as err:  # noqa: BLE001 - one line naming the entry
                raise TunerError(f"{where}.scenarios: {err}") from None

    def label(self, scenario: str) -> str:
        """``name on scenario``."""
        return f"{self.name} on {scenario}"


#: The built-in set: what a car must survive whatever its tuning. Grip steps (a drop to a
#: quarter of the tuning manoeuvre's grip and back; grip halved in the tuning manoeuvre's
#: corner), 20 ms of wheel-speed delay with a 30 ms inverter lag, a tire 1.6 times stiffer and
#: one 0.6 times as stiff (``LKX``), and the nominal car over the 100 s ESC cycles: the
#: optimal-slip estimate's accuracy shows only over many events, and a tuning judged on the
#: tuning and braking manoeuvres alone chose an ESC gain and horizon that the verification
#: found worse over the cycles (the GT car: slip RMS 0.499 against the defaults' 0.483 pp,
#: refused; with the cycles in the set, passed: optimal-slip error 0.071 against 0.072 pp).
STANDARD: tuple[Perturbation, ...] = (
    Perturbation("grip-deep-drop", set=(("road.time_steps", [[5.0, 0.15, 0.15],
                                                             [7.0, 0.6, 0.6]]),)),
    Perturbation("grip-lost-in-corner", set=(("road.time_steps", [[8.5, 0.3, 0.3],
                                                                  [10.5, 0.6, 0.6]]),)),
    Perturbation("delay-and-lag", set=(("vehicle.sensors.wheel_speed_delay", 0.02),
                                       ("vehicle.motor.time_constant", 0.03))),
    Perturbation("stiff-tire", scale=(("tire.LKX", 1.6),)),
    Perturbation("soft-tire", scale=(("tire.LKX", 0.6),)),
    Perturbation("esc-cycles", scenarios=("paper-esc-cycles",)),
)


def parse_robustness(value: str | Path | None) -> tuple[Perturbation, ...] | None:
    """``--robustness``: ``standard`` (:data:`STANDARD`), ``none`` (no perturbed runs) or a
    TOML file of ``[run.NAME]`` tables; None when not given."""
    if value is None:
        return None
    text = str(value)
    if text == "standard":
        return STANDARD
    if text == "none":
        return ()
    path = Path(text)
    if not path.is_file():
        raise TunerError(f"--robustness: expected {' or '.join(SET_NAMES)} or a TOML file of "
                         f"[run.NAME] tables, received {text!r} (no such file)")
    from wheelslip.config import read_toml

    try:
        data = read_toml(path)
    except ConfigError as err:
        raise TunerError(f"--robustness: {err}") from None
    runs = data.get("run")
    if set(data) != {"run"} or not isinstance(runs, dict) or not runs:
        raise TunerError(f"--robustness {path}: expected only [run.NAME] tables, received "
                         f"{', '.join(sorted(data)) or 'nothing'}")
    out = []
    for name, table in runs.items():
        where = f"--robustness {path}: run.{name}"
        if not isinstance(table, dict):
            raise TunerError(f"{where}: expected a table with set, scale or scenarios, "
                             f"received {table!r}")
        out.append(Perturbation.from_dict({"name": name, **table}, where))
    return tuple(out)


def from_meta(items: Sequence[Any] | None) -> tuple[Perturbation, ...]:
    """The set stored in a session's meta table (none in files of earlier versions)."""
    return tuple(Perturbation.from_dict(d, "robustness") for d in items or ())


def _set_path(tree: dict[str, Any], path: str, value: Any) -> None:
    node = tree
    *head, leaf = path.split(".")
    for part in head:
        node = node.setdefault(part, {})
    node[leaf] = value


def nominal_value(cfg: Any, path: str) -> float:
    """The nominal car's value of ``path``: a configuration field, or the tire's coefficient
    (a scaling factor the configuration leaves to the tire file)."""
    from wheelslip.tune.params import config_value

    if path.startswith("tire."):
        name = path.split(".", 1)[1]
        return float(cfg.make_tire().coefficients.get(name, 1.0))
    return config_value(cfg, path)


def perturbed_overrides(p: Perturbation, nominal: Any, scenario: Any,
                        candidate: Mapping[str, Any]) -> dict[str, Any]:
    """Configuration overrides of the run of ``p`` on ``scenario`` (a :class:`Scenario`):
    ``candidate`` (the tuned values), the perturbation (scales of the ``nominal``
    configuration's values) and the manoeuvre's road edited by its ``road.*`` fields."""
    over: dict[str, Any] = deep_merge({}, dict(candidate))
    base = nominal.road.model_dump() if nominal.road is not None else dict(scenario.road)
    road: dict[str, Any] = {}
    for path, value in p.set:
        if path.startswith("road."):
            _set_path(road, path.split(".", 1)[1], _plain(value))
        else:
            _set_path(over, path, _plain(value))
    for path, factor in p.scale:
        if path.startswith("road."):
            key = path.split(".", 1)[1]
            _set_path(road, key, float(base[key]) * factor)
        else:
            _set_path(over, path, nominal_value(nominal, path) * factor)
    if road:
        over["road"] = deep_merge(base, road)
    return over


def perturbed_config(p: Perturbation, config_path: str | None, scenario: str,
                     candidate: Mapping[str, Any]):
    """The configuration of the run of ``p`` on ``scenario`` for the candidate overrides
    ``candidate``; a one-line TunerError when the configuration refuses a value."""
    from wheelslip.scenarios import get_scenario
    from wheelslip.setup.config import load_config

    nominal = load_config(config_path, overrides=dict(candidate))
    try:
        over = perturbed_overrides(p, nominal, get_scenario(scenario), candidate)
    except (TypeError, ValueError, KeyError, AttributeError) as err:
        raise TunerError(f"robustness run {p.name!r}: scale: expected numeric fields of the "
                         f"configuration or the road ({type(err).__name__}: {err})") from None
    try:
        return load_config(config_path, overrides=over)
    except ConfigError as err:
        raise TunerError(f"robustness run {p.name!r}: the configuration refuses it ({err})"
                         ) from None


def check_runs(runs: Sequence[Perturbation], config_path: str | None, scenarios: Sequence[str],
               names: Sequence[str], lower: Sequence[float], upper: Sequence[float],
               integer: Sequence[int] = (), controller: str | None = None) -> None:
    """Load the configuration of every run of ``runs`` on each manoeuvre it runs on, with
    the tuned parameters at their bounds, and build its controller, so a value the
    configuration or the controller refuses is a one-line TunerError before a session file is
    created."""
    from wheelslip.errors import ControllerError
    from wheelslip.setup import make_controller
    from wheelslip.tune.defaults import DEFAULT_CONTROLLER
    from wheelslip.tune.params import overrides

    for x in (lower, upper):
        cand = overrides(names, [float(v) for v in x], integer)
        for p in runs:
            for sc in p.runs_on(scenarios):
                cfg = perturbed_config(p, config_path, sc, cand)
                try:
                    make_controller(controller or DEFAULT_CONTROLLER, cfg)
                except ControllerError as err:
                    raise TunerError(f"robustness run {p.name!r}: the controller refuses "
                                     f"it ({err})") from None


def describe(runs: Sequence[Perturbation]) -> str:
    """One line: the runs' names, or ``none``."""
    return ", ".join(p.name for p in runs) or "none"


def canonical(runs: Sequence[Perturbation]) -> str:
    """JSON of the set (for messages and comparisons)."""
    return json.dumps([p.to_dict() for p in runs], sort_keys=True)
