"""The sweep file: which scenario, which controllers, which parameters to vary and how.

A sweep TOML file has four sections::

    [sweep]
    scenario = "paper-tuning-manoeuvre"
    controllers = ["mpc-esc", "pid-smc"]   # or "fmu:ctrl.fmu" (an FMU, docs/fmi.md)
    map = "map.toml"         # optional channel map of the fmu: controllers
    seed = 1                 # seeds the random draws and every run's sensor noise
    samples = 20             # number of joint random draws (if any parameter is random)
    repeats = 1              # noise seeds per condition
    duration = 4.0           # optional override of the scenario's duration (s)
    config = "car.toml"      # optional base configuration file, relative to this file

    [base]                   # optional overrides of the base configuration (config-file layout)
    simulation = { dt = 0.001 }

    [parameters]             # dotted paths into the run configuration
    "road.mu" = { values = [0.3, 0.6, 1.0] }          # a grid
    "tire.LKX" = { uniform = [0.8, 1.2] }             # a random draw
    "vehicle.body.mass" = { loguniform = [1100.0, 1400.0] }
    "controller.mpc.N" = { randint = [200, 1450] }    # inclusive
    "faults.wheel_dropout_prob" = { choice = [0.0, 0.01] }
    "faults.events.0.start" = { values = [1.0, 3.5] }   # a field of the first fault event
    "sweep.config" = { values = ["defaults", "gt_car.toml"] }  # the base configuration

    [faults]                 # optional faults (wheelslip.faults, docs/faults.md)
    wheel_dropout_mode = "hold"
    [[faults.events]]
    kind = "stuck"
    channel = "omega_RL"
    start = 1.0

Grids combine as a Cartesian product; the random parameters are drawn jointly ``samples`` times
(each parameter from its own generator seeded by the sweep seed and its name, so adding a
parameter does not change the others' draws), and every draw is combined with every grid point.
Every path is checked against the configuration model when the file is loaded; an unknown one is a
one-line :class:`~wheelslip.errors.ConfigError` naming it.
"""

from __future__ import annotations

import json
import math
import types
import typing
import zlib
from itertools import product
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, Field, field_validator, model_validator

from ..config import StrictModel, read_toml, validate
from ..control.stack import CONTROLLER_NAMES
from ..errors import ConfigError
from ..faults import FaultEvent
from ..fmi.spec import is_fmu, resolve_name
from ..setup.config import Config, TireConfig
from ..tire.coefficients import SCALING_FACTORS
from .faults import FaultsConfig

#: Ways a parameter can vary; a parameter table has exactly one of them.
GRID_KINDS = ("values",)
RANDOM_KINDS = ("uniform", "loguniform", "randint", "choice")
KINDS = GRID_KINDS + RANDOM_KINDS
#: Roots of a parameter path: the run configuration's sections, the sweep's faults and
#: ``sweep.config``.
ROOTS = ("vehicle", "tire", "controller", "road", "simulation", "faults", "sweep")
#: The parameter that swaps the base configuration file (relative to the sweep file), e.g. one
#: sweep over the example cars.
CONFIG_PARAMETER = "sweep.config"
#: The ``sweep.config`` value that stands for the package's car (no file).
DEFAULTS = "defaults"


class SweepSection(StrictModel):
    """``[sweep]``: what to run and how many times."""

    name: str | None = Field(None, description="label of the sweep (default: the file's stem)")
    scenario: str = Field(description="scenario name (see `wheelslip scenarios`)")
    controllers: list[str] = Field(min_length=1, description="controllers to compare")
    seed: int = Field(0, ge=0, description="seed of the random draws and of every run's noise")
    samples: int | None = Field(None, ge=1, description="number of joint random draws")
    repeats: int = Field(1, ge=1, description="sensor-noise seeds per condition")
    duration: float | None = Field(None, gt=0.0, description="duration override (s)")
    config: str | None = Field(None, description="base configuration file (relative path ok)")
    map: str | None = Field(None, description="channel map of the fmu: controllers (docs/fmi.md)")

    @field_validator("controllers")
    @classmethod
    def _known_controllers(cls, v: list[str]) -> list[str]:
        for c in v:
            if c not in CONTROLLER_NAMES and not is_fmu(c):
                raise ValueError(f"expected one of {', '.join(CONTROLLER_NAMES)} or "
                                 f"fmu:PATH.fmu, got {c!r}")
        if len(set(v)) != len(v):
            raise ValueError(f"expected distinct controllers, got {v}")
        return v


def _canon(x: Any) -> str:
    return json.dumps(x, sort_keys=True)


class ParameterSpec(StrictModel):
    """One swept parameter: a grid (``values``) or a random draw (``uniform``, ``loguniform``,
    ``randint`` (inclusive integers) or ``choice``); ``n`` may repeat ``[sweep] samples``."""

    values: list[Any] | None = None
    uniform: tuple[float, float] | None = None
    loguniform: tuple[float, float] | None = None
    randint: tuple[int, int] | None = None
    choice: list[Any] | None = None
    n: int | None = Field(None, ge=1, description="number of random draws (random kinds only)")

    @model_validator(mode="after")
    def _one_kind(self) -> ParameterSpec:
        given = [k for k in KINDS if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"expected exactly one of {', '.join(KINDS)}, got {given or 'none'}")
        kind = given[0]
        if kind == "values" and self.n is not None:
            raise ValueError("'n' applies to random draws, not to a 'values' grid")
        if kind in ("values", "choice"):
            seq = getattr(self, kind)
            if not seq:
                raise ValueError(f"{kind}: expected a non-empty list, got []")
            canon = [_canon(x) for x in seq]
            if len(set(canon)) != len(canon):
                dup = next(x for x in canon if canon.count(x) > 1)
                raise ValueError(f"{kind}: expected distinct entries, got {dup} twice")
        elif kind in ("uniform", "loguniform", "randint"):
            lo, hi = getattr(self, kind)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"{kind}: expected finite [lo, hi] with lo < hi, got [{lo}, {hi}]")
            if kind == "loguniform" and lo <= 0.0:
                raise ValueError(f"loguniform: expected 0 < lo, got [{lo}, {hi}]")
        return self

    @property
    def kind(self) -> str:
        return next(k for k in KINDS if getattr(self, k) is not None)

    @property
    def is_random(self) -> bool:
        return self.kind in RANDOM_KINDS

    def draw(self, rng: np.random.Generator, n: int) -> list[Any]:
        """``n`` random values (plain Python numbers or the ``choice`` entries)."""
        if self.uniform is not None:  # exactly one kind is given (_one_kind)
            lo, hi = self.uniform
            return [float(x) for x in rng.uniform(lo, hi, n)]
        if self.loguniform is not None:
            lo, hi = self.loguniform
            return [float(x) for x in np.exp(rng.uniform(math.log(lo), math.log(hi), n))]
        if self.randint is not None:
            ilo, ihi = self.randint
            return [int(x) for x in rng.integers(ilo, ihi, n, endpoint=True)]
        if self.choice is not None:
            idx = rng.integers(0, len(self.choice), n)
            return [self.choice[int(i)] for i in idx]
        raise ValueError(f"{self.kind} is not a random draw")

    @property
    def grid(self) -> list[Any]:
        """The ``values`` of a grid parameter."""
        if self.values is None:
            raise ValueError(f"{self.kind} is a random draw, not a 'values' grid")
        return self.values


class SweepSpec(StrictModel):
    """A validated sweep file."""

    sweep: SweepSection
    parameters: dict[str, ParameterSpec] = Field(default_factory=dict)
    base: dict[str, Any] = Field(default_factory=dict, description="base-configuration overrides")
    faults: FaultsConfig = FaultsConfig()
    source: str = Field("<memory>", description="the file it was read from")
    base_dir: str = Field(".", description="directory relative paths resolve against")

    @property
    def name(self) -> str:
        return self.sweep.name or Path(self.source).stem

    @property
    def n_samples(self) -> int:
        """Number of joint random draws (1 if no parameter is random)."""
        return (self.sweep.samples or 1) if self.random_parameters else 1

    @property
    def grid_parameters(self) -> list[str]:
        return [k for k, p in self.parameters.items() if not p.is_random]

    @property
    def random_parameters(self) -> list[str]:
        return [k for k, p in self.parameters.items() if p.is_random]

    def config_path(self, name: str | None = None) -> Path | None:
        """The base configuration file (``name``, e.g. a ``sweep.config`` parameter's value, or
        ``[sweep] config``), resolved against the sweep file's directory."""
        name = self.sweep.config if name is None else name
        if name is None or name == DEFAULTS:
            return None
        p = Path(name)
        return p if p.is_absolute() else Path(self.base_dir) / p

    def points(self) -> list[dict[str, Any]]:
        """Every parameter point (dotted path -> value): grid product x joint random draws."""
        grid = self.grid_parameters
        combos = list(product(*(self.parameters[k].grid for k in grid))) if grid else [()]
        rand = self.random_parameters
        n = self.n_samples
        draws = {
            k: self.parameters[k].draw(np.random.default_rng([self.sweep.seed, _name_code(k)]), n)
            for k in rand
        }
        out = []
        for combo in combos:
            for i in range(n if rand else 1):
                pt = dict(zip(grid, combo, strict=True))
                pt.update({k: draws[k][i] for k in rand})
                out.append(pt)
        return out


def _name_code(name: str) -> int:
    return zlib.crc32(name.encode())


def _submodel(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model inside an annotation (``M``, ``M | None``), or None for a leaf."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        for arg in typing.get_args(annotation):
            m = _submodel(arg)
            if m is not None:
                return m
    return None


def check_parameter_path(path: str) -> None:
    """Raise ValueError unless ``path`` names a field of the run configuration or of the faults.

    Walks the pydantic models field by field (``road.mu``, ``vehicle.body.mass``,
    ``controller.mpc.N``, ``tire.LKX``, ``faults.wheel_dropout_prob``).
    """
    parts = path.split(".")
    if parts[0] not in ROOTS:
        raise ValueError(f"unknown section {parts[0]!r} (expected one of: {', '.join(ROOTS)})")
    if parts[0] == "sweep":
        if path != CONFIG_PARAMETER:
            raise ValueError(f"sweep: expected {CONFIG_PARAMETER} (the base configuration file), "
                             f"got {path}")
        return
    if parts[:2] == ["faults", "events"] and len(parts) > 2:
        if not parts[2].isdigit():
            raise ValueError(f"faults.events: expected an event number (faults.events.0), got "
                             f"{parts[2]!r}")
        if len(parts) > 4 or (len(parts) == 4 and parts[3] not in FaultEvent.model_fields):
            raise ValueError(f"faults.events.{parts[2]}: expected a field of an event "
                             f"({', '.join(FaultEvent.model_fields)}), got "
                             f"{'.'.join(parts[3:])!r}")
        return
    model: type[BaseModel] | None = FaultsConfig if parts[0] == "faults" else Config
    start = 1 if parts[0] == "faults" else 0
    where = parts[0] if start else ""
    for i, part in enumerate(parts[start:], start):
        if model is None:
            raise ValueError(f"{where} is a value, it has no field {part!r}")
        if model is TireConfig and part not in model.model_fields:
            if part not in SCALING_FACTORS or i != len(parts) - 1:
                raise ValueError(
                    f"tire has no field {part!r} (expected 'file' or a scaling factor such as "
                    f"LMUX, LKX)"
                )
            return
        fields = model.model_fields
        if part not in fields or part == "base_dir":
            names = ", ".join(k for k in fields if k != "base_dir")
            raise ValueError(f"{where or 'the configuration'} has no field {part!r} "
                             f"(expected one of: {names})")
        model = _submodel(fields[part].annotation)
        where = f"{where}.{part}" if where else part
    if model is not None:
        raise ValueError(f"{path} is a whole section; name a field in it, e.g. {path}.<field>")


def _is_leaf(path: str) -> bool:
    try:
        check_parameter_path(path)
    except ValueError:
        return False
    return True


def _flatten(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"road": {"mu": {"values": ...}}}`` -> ``{"road.mu": {"values": ...}}`` (TOML tables
    written without quoting the dotted key nest; a table holding a kind key is a parameter)."""
    out: dict[str, Any] = {}
    for key, val in tree.items():
        name = f"{prefix}.{key}" if prefix else key
        table = isinstance(val, dict) and val and not set(val) & set(KINDS + ("n",))
        if table and not _is_leaf(name):
            out.update(_flatten(val, name))
        else:
            out[name] = val
    return out


def parse_sweep(data: dict[str, Any], source: str = "<memory>", base_dir: str = ".") -> SweepSpec:
    """Validate a sweep given as a dict (the parsed TOML); every parameter path is checked.

    Raises
    ------
    ConfigError
        One line naming the section, parameter or field and what was expected.
    """
    data = dict(data)
    unknown = set(data) - {"sweep", "parameters", "base", "faults"}
    if unknown:
        raise ConfigError(f"{source}: unknown section {sorted(unknown)[0]!r} "
                          f"(expected: sweep, parameters, base, faults)")
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        raise ConfigError(f"{source}: parameters: expected a table, got {params!r}")
    flat = _flatten(params)
    for name, val in flat.items():
        try:
            check_parameter_path(name)
        except ValueError as err:
            raise ConfigError(f"{source}: unknown parameter {name!r}: {err}") from None
        if not isinstance(val, dict):
            raise ConfigError(
                f"{source}: parameters.{name!r}: expected a table with one of "
                f"{', '.join(KINDS)}, got {val!r}"
            )
    data["parameters"] = flat
    spec = validate(SweepSpec, {**data, "source": source, "base_dir": base_dir}, source)
    rand = spec.random_parameters
    ns = {n for k in rand if (n := spec.parameters[k].n) is not None}
    if spec.sweep.samples is not None:
        ns.add(spec.sweep.samples)
    if len(ns) > 1:
        raise ConfigError(f"{source}: random parameters: expected one number of draws "
                          f"(sweep.samples or n), got {sorted(ns)}")
    if rand and not ns:
        raise ConfigError(f"{source}: sweep.samples: expected the number of random draws for "
                          f"{', '.join(rand)}, got none")
    if rand and spec.sweep.samples is None:
        sweep = spec.sweep.model_copy(update={"samples": ns.pop()})
        spec = spec.model_copy(update={"sweep": sweep})
    return _resolve_fmus(spec)


def _resolve_fmus(spec: SweepSpec) -> SweepSpec:
    """The fmu: controllers with absolute paths (against the sweep file's directory) and the
    sweep's ``map``, each FMU and map checked to exist, so every worker finds them."""
    sw = spec.sweep
    if sw.map is not None and not any(is_fmu(c) for c in sw.controllers):
        raise ConfigError(f"{spec.source}: sweep.map: expected with an fmu: controller, the "
                          f"controllers are {', '.join(sw.controllers)}")
    names = [resolve_name(c, spec.base_dir, sw.map) for c in sw.controllers]
    for c in names:
        if is_fmu(c):
            from ..fmi.spec import parse

            fs = parse(c)
            for what, p in (("the FMU", fs.path), ("the map", fs.map)):
                if p is not None and not p.is_file():
                    raise ConfigError(f"{spec.source}: sweep.controllers: {what} {p} of "
                                      f"{c!r} is not a file")
    if names == sw.controllers:
        return spec
    return spec.model_copy(update={"sweep": sw.model_copy(update={"controllers": names})})


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep TOML file (see the module docstring for the layout)."""
    p = Path(path)
    return parse_sweep(read_toml(p), source=str(p), base_dir=str(p.resolve().parent))
