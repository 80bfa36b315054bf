"""Units of the channels a team names in a map file (a log's for replay, an FMU's variables for
an FMU controller): the unit names understood, their dimension and factor to SI, and one entry of
a map, ``name`` or ``{name, unit, scale, offset}``, read and checked once here."""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Unit name -> (dimension, factor to SI).
UNITS: dict[str, tuple[str, float]] = {
    "rad/s": ("angular speed", 1.0), "rpm": ("angular speed", 2.0 * math.pi / 60.0),
    "deg/s": ("angular speed", math.pi / 180.0),
    "m/s^2": ("acceleration", 1.0), "m/s2": ("acceleration", 1.0), "g": ("acceleration", 9.80665),
    "m/s": ("speed", 1.0), "km/h": ("speed", 1.0 / 3.6),
    "rad": ("angle", 1.0), "deg": ("angle", math.pi / 180.0),
    "N m": ("torque", 1.0), "Nm": ("torque", 1.0), "N.m": ("torque", 1.0),
    "-": ("fraction", 1.0), "%": ("fraction", 0.01),
    "s": ("time", 1.0), "ms": ("time", 1e-3), "us": ("time", 1e-6),
}


@dataclass(frozen=True)
class Source:
    """Where one channel comes from: the other side's ``name``; value in SI =
    ``value * unit factor * scale + offset`` (offset in SI)."""

    name: str
    unit: str
    scale: float = 1.0
    offset: float = 0.0

    @property
    def gain(self) -> float:
        """SI per unit of the other side's value: ``unit factor * scale``."""
        return UNITS[self.unit][1] * self.scale


def dimension_of(unit: str) -> str:
    """The dimension of a unit of :data:`UNITS` (``"rad/s"`` -> ``"angular speed"``)."""
    return UNITS[unit][0]


def parse_source(where: str, entry: object, dimension: str, default_unit: str,
                 error: type[Exception], what: str = "channel") -> Source:
    """One map entry (a name, or a table ``name``, ``unit``, ``scale``, ``offset``) checked:
    the unit must be one of ``dimension``; ``error`` (a WheelslipError subclass) names ``where``."""
    if isinstance(entry, str):
        entry = {"name": entry}
    if not isinstance(entry, dict) or not isinstance(entry.get("name"), str):
        raise error(f"{where}: expected a {what} name or a table with name = "
                    f"\"...\" (and unit, scale, offset), got {entry!r}")
    unknown = set(entry) - {"name", "unit", "scale", "offset"}
    if unknown:
        raise error(f"{where}: unknown key {sorted(unknown)[0]!r}; expected name, unit, "
                    "scale, offset")
    unit = entry.get("unit", default_unit)
    if unit not in UNITS or UNITS[unit][0] != dimension:
        ok = ", ".join(u for u, (d, _) in UNITS.items() if d == dimension)
        raise error(f"{where}.unit: expected a unit of {dimension} ({ok}), got {unit!r}")
    for key in ("scale", "offset"):
        v = entry.get(key, 0.0 if key == "offset" else 1.0)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise error(f"{where}.{key}: expected a finite number, got {v!r}")
    if entry.get("scale", 1.0) == 0:
        raise error(f"{where}.scale: expected a non-zero number, got 0")
    return Source(entry["name"], unit, float(entry.get("scale", 1.0)),
                  float(entry.get("offset", 0.0)))
