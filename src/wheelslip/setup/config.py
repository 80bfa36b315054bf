"""The full run configuration: car, tire, controllers, road override and simulation settings.

A user TOML file holds any subset of the sections ``[vehicle]``, ``[tire]``, ``[controller]``,
``[road]``, ``[simulation]`` and ``[faults]`` (:mod:`wheelslip.faults`); what it leaves out keeps
the package defaults. Unknown keys are errors naming the dotted field.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from pydantic import Field, field_validator, model_serializer, model_validator

from ..config import StrictModel, deep_merge, read_toml, validate
from ..control.config import ControllerConfig
from ..errors import ConfigError
from ..faults import FaultsConfig
from ..scenarios import Scenario
from ..tire import MagicFormula52, load_default
from ..tire import load as load_tire
from ..tire.coefficients import SCALING_FACTORS as SCALING_NAMES
from ..vehicle.params import VehicleConfig, load_vehicle_config
from ..vehicle.road import RoadConfig


class TireConfig(StrictModel):
    """``[tire]``: an optional .tir file (path relative to the config file) and scaling factors
    (e.g. ``LMUX = 0.9``, ``LKX = 1.2``) that replace the file's values."""

    model_config = StrictModel.model_config | {"extra": "allow"}
    file: str | None = None

    @model_validator(mode="after")
    def _known_scalings(self) -> TireConfig:
        for key, val in (self.model_extra or {}).items():
            if key not in SCALING_NAMES:
                raise ValueError(
                    f"unknown key {key!r} (expected 'file' or a scaling factor: "
                    f"{', '.join(SCALING_NAMES)})"
                )
            if (not isinstance(val, int | float) or isinstance(val, bool)
                    or not (math.isfinite(val) and val >= 0)):
                raise ValueError(f"{key}: expected a finite number >= 0, got {val!r}")
        return self

    @property
    def scaling(self) -> dict[str, float]:
        return {k: float(v) for k, v in (self.model_extra or {}).items()}


class SimulationConfig(StrictModel):
    """``[simulation]``: controller period, plant step and noise seed."""

    ts: float = Field(0.005, gt=0.0, description="controller period (s)")
    dt: float = Field(0.0025, gt=0.0, description="plant integration step (s), must divide ts")
    seed: int = Field(0, ge=0, description="seed of the sensor-noise generator")

    @field_validator("dt")
    @classmethod
    def _not_tiny(cls, v: float) -> float:
        if v < 1e-5:
            raise ValueError(f"dt must be >= 1e-5 s, got {v}")
        return v


class Config(StrictModel):
    """Everything one simulation needs, validated once."""

    vehicle: VehicleConfig
    tire: TireConfig = TireConfig()
    controller: ControllerConfig = ControllerConfig()
    road: RoadConfig | None = None
    simulation: SimulationConfig = SimulationConfig()
    faults: FaultsConfig = FaultsConfig()
    base_dir: str = Field(".", description="directory relative paths (tire file) resolve against")

    @model_serializer(mode="wrap")
    def _without_default_faults(self, handler: Any) -> dict[str, Any]:
        # no faults: the dump (and config_hash) is the one from before [faults] existed
        out = handler(self)
        if isinstance(out, dict) and self.faults == FaultsConfig():
            out.pop("faults", None)
        return out

    def make_tire(self) -> MagicFormula52:
        """The tire: the configured file (or the package default) with the configured scalings."""
        if self.tire.file:
            path = Path(self.tire.file)
            if not path.is_absolute():
                path = Path(self.base_dir) / path
            tire = load_tire(path)
        else:
            tire = load_default()
        return tire.with_scaling(**self.tire.scaling) if self.tire.scaling else tire


#: Controller torque rate limit per N m of the car's peak motor torque (1/s): full torque in
#: 12.5 ms, the default car's 40 000 N m/s at 500 N m. The limit follows the car.
RATE_PER_TORQUE = 80.0


def _rate_limit_from_car(data: dict[str, Any], vehicle) -> dict[str, Any]:
    """``data`` with ``controller.limits.rate_max`` scaled to the car's peak motor torque,
    unless the user set it."""
    limits = (data.get("controller") or {}).get("limits") or {}
    if not isinstance(limits, dict) or "rate_max" in limits:
        return data
    peak = max(vehicle.motor.torque_max, vehicle.motor.regen_torque_max)
    if not peak > 0:
        return data
    return deep_merge(data, {"controller": {"limits": {"rate_max": RATE_PER_TORQUE * peak}}})


def load_config(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> Config:
    """Package defaults, deep-merged with a TOML file and then with ``overrides``. The
    controller's torque rate limit follows the car (:data:`RATE_PER_TORQUE`) unless set."""
    data: dict[str, Any] = {}
    source = "defaults"
    if path is not None:
        data = read_toml(path)
        source = str(path)
        data.setdefault("base_dir", str(Path(path).resolve().parent))
    if overrides:
        data = deep_merge(data, overrides)
    unknown = set(data) - set(Config.model_fields)
    if unknown:
        raise ConfigError(
            f"{source}: unknown section {sorted(unknown)[0]!r} "
            f"(expected one of: {', '.join(k for k in Config.model_fields if k != 'base_dir')})"
        )
    vehicle = load_vehicle_config(overrides=data.pop("vehicle", None) or {}, source=source,
                                  prefix="vehicle.")
    if isinstance(data.get("controller", {}), dict):
        data = _rate_limit_from_car(data, vehicle)
    return validate(Config, {"vehicle": vehicle, **data}, source)


def scenario_config(cfg: Config, scenario: Scenario) -> Config:
    """The configuration for a scenario: its controller settings merged under the user's."""
    if not scenario.controller:
        return cfg
    merged = deep_merge(scenario.controller, cfg.controller.model_dump(exclude_unset=True))
    # validate only what was set, so fields left at their defaults stay "unset" and the car can
    # still fill the prediction model and limits (see runner.controller_config_for)
    ctrl = validate(ControllerConfig, merged, "scenario")
    return cfg.model_copy(update={"controller": ctrl})
