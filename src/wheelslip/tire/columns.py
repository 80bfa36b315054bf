"""Column maps for measured tire data in other layouts: ``wheelslip tire fit --columns MAP``.

A map is a TOML file that says, for each quantity of :mod:`wheelslip.tire.measured` (``fz,
kappa, alpha, gamma, vx, fx, fy``, optional ``mz, pressure, rl, t, temp``), which channel of
the file holds it, in which unit and with which sign; every other channel of the file must be
listed in ``ignore``. Example (the built-in ``ttc`` preset, spelled out)::

    header_line = 2          # 1-based line with the channel names (default 1)
    units_line = 3           # line with the units (default 0: none)
    delimiter = "auto"       # ",", "tab", "space" or "auto" (the header line decides)
    convention = "SAE"       # "ISO-W" (default) or "SAE": Fz, alpha, Fy, Mz change sign
    ignore = ["N", "RE", "MX", "NFX", "NFY", "RST", "TSTI", "TSTO", "AMBTMP", "SL"]

    [columns]
    fz = "FZ"                              # unit from the units line (or SI without one)
    alpha = { name = "SA", unit = "deg" }  # a unit in the map must agree with the units line
    kappa = { name = "SR", sign = 1 }      # an explicit sign overrides the convention
    rl = { name = "RL", unit = "cm" }      # loaded radius: the fitted file's unloaded radius
    t = "ET"                               # time (s): the warm-up and transition rules
    temp = "TSTC"                          # tread temperature (degC): the warm-up rule

A map file may start from a preset (``preset = "ttc"``) and change any of it. Units: N, kN,
lbf; rad, deg; -, %, (none); m/s, km/h (kph), mph; Pa, kPa, bar, psi; N m, lbf ft; m, cm, mm,
in; s, ms; degC (temperatures in degC only: a kelvin or fahrenheit scale needs an offset).
SAE (y right, z down) to ISO-W (y left, z up): Fz, Fy, alpha and Mz change sign, kappa, Fx and
the inclination angle do not (with the usual negative cornering stiffness in both).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..errors import MeasurementError

#: Quantities of a measured point and their dimension.
QUANTITIES = {
    "fz": "force", "kappa": "ratio", "alpha": "angle", "gamma": "angle", "vx": "speed",
    "fx": "force", "fy": "force", "mz": "moment", "pressure": "pressure", "rl": "length",
    "t": "time", "temp": "temperature",
}
#: Unit -> (dimension, factor to SI). Spellings are compared case-insensitively.
UNITS = {
    "n": ("force", 1.0), "kn": ("force", 1e3), "lbf": ("force", 4.4482216152605),
    "lb": ("force", 4.4482216152605),
    "rad": ("angle", 1.0), "deg": ("angle", math.pi / 180.0), "degree": ("angle", math.pi / 180),
    "-": ("ratio", 1.0), "1": ("ratio", 1.0), "": ("ratio", 1.0), "none": ("ratio", 1.0),
    "unitless": ("ratio", 1.0), "%": ("ratio", 0.01),
    "m/s": ("speed", 1.0), "km/h": ("speed", 1 / 3.6), "kph": ("speed", 1 / 3.6),
    "mph": ("speed", 0.44704),
    "pa": ("pressure", 1.0), "kpa": ("pressure", 1e3), "bar": ("pressure", 1e5),
    "psi": ("pressure", 6894.757293168),
    "m": ("length", 1.0), "cm": ("length", 0.01), "mm": ("length", 1e-3),
    "in": ("length", 0.0254),
    "n m": ("moment", 1.0), "n-m": ("moment", 1.0), "nm": ("moment", 1.0),
    "lbf ft": ("moment", 1.3558179483314), "ft lbf": ("moment", 1.3558179483314),
    "ft-lbf": ("moment", 1.3558179483314), "lbf-ft": ("moment", 1.3558179483314),
    "s": ("time", 1.0), "sec": ("time", 1.0), "ms": ("time", 1e-3),
    "degc": ("temperature", 1.0), "deg c": ("temperature", 1.0), "°c": ("temperature", 1.0),
    "c": ("temperature", 1.0),
}
#: SI unit of each dimension (a channel without a unit is taken to be in it).
SI = {"force": "N", "ratio": "-", "angle": "rad", "speed": "m/s", "pressure": "Pa",
      "moment": "N m", "length": "m", "time": "s", "temperature": "degC"}
#: Quantities whose sign SAE and ISO-W axes differ in.
SAE_FLIPPED = ("fz", "alpha", "fy", "mz")
DELIMITERS = {"auto": None, ",": ",", "comma": ",", "tab": "\t", "\t": "\t", "space": " ",
              " ": " "}

PRESETS: dict[str, dict] = {
    # Tire Test Consortium (Calspan TIRF) run files, ASCII (.dat): a description line, the
    # channel names, their units, then tab-separated rows; SAE axes. kappa from SR, the slip
    # ratio from the effective rolling radius RE (the ISO definition); SL (from the loaded
    # radius) is ignored; RL (loaded radius) gives the fitted file's unloaded radius; ET
    # (elapsed time) and TSTC (centre tread temperature) feed the warm-up and transition rules
    # (:mod:`wheelslip.tire.rigfilter`).
    "ttc": {
        "header_line": 2, "units_line": 3, "delimiter": "auto", "convention": "SAE",
        "ignore": ["N", "RE", "MX", "NFX", "NFY", "RST", "TSTI", "TSTO", "AMBTMP", "SL"],
        "columns": {"fz": "FZ", "kappa": "SR", "alpha": "SA", "gamma": "IA", "vx": "V",
                    "fx": "FX", "fy": "FY", "mz": "MZ", "pressure": "P", "rl": "RL",
                    "t": "ET", "temp": "TSTC"},
    },
}


@dataclass(frozen=True)
class Channel:
    """One mapped quantity: the file's channel ``name``, its ``unit`` (None: from the units
    line, else SI) and the ``sign`` that turns it into ISO-W."""

    name: str
    unit: str | None
    sign: float


@dataclass(frozen=True)
class ColumnMap:
    """How to read a foreign file: channel per quantity, ignored channels, file layout."""

    channels: dict[str, Channel]
    ignore: frozenset[str] = frozenset()
    header_line: int = 1
    units_line: int = 0
    delimiter: str | None = ","  # None: decided by the header line
    source: str = ""

    def quantity_of(self, channel: str) -> str | None:
        """The quantity that file channel ``channel`` maps to, or None."""
        for q, ch in self.channels.items():
            if ch.name.lower() == channel.lower():
                return q
        return None


def unit_factor(unit: str, quantity: str, where: str) -> float:
    """Factor from ``unit`` to SI for ``quantity``; MeasurementError naming ``where`` else."""
    key = " ".join(unit.strip().lower().replace("·", " ").split())
    dim = QUANTITIES[quantity]
    if key not in UNITS:
        raise MeasurementError(
            f"{where}: unknown unit {unit!r}, expected one of "
            + ", ".join(u for u, (d, _) in UNITS.items() if d == dim and u)
        )
    d, f = UNITS[key]
    if d != dim:
        raise MeasurementError(
            f"{where}: unit {unit!r} is a {d} unit, expected a {dim} unit for {quantity} "
            f"(e.g. {SI[dim]})"
        )
    return f


def _parse(raw: dict, source: str) -> ColumnMap:
    """A ColumnMap from the TOML table ``raw`` (a preset merged in first)."""
    raw = dict(raw)
    preset = raw.pop("preset", None)
    if preset is not None:
        if preset not in PRESETS:
            raise MeasurementError(
                f"{source}: preset: expected one of {', '.join(PRESETS)}, got {preset!r}"
            )
        base = {**PRESETS[preset], "columns": dict(PRESETS[preset]["columns"])}
        base["columns"].update(raw.pop("columns", {}))
        base.update(raw)
        raw = base
    known = {"header_line", "units_line", "delimiter", "convention", "ignore", "columns"}
    for k in raw:
        if k not in known:
            raise MeasurementError(
                f"{source}: unknown key {k!r}, expected preset, {', '.join(sorted(known))}"
            )
    conv = str(raw.get("convention", "ISO-W")).upper()
    if conv not in ("ISO-W", "ISO", "SAE"):
        raise MeasurementError(f"{source}: convention: expected 'ISO-W' or 'SAE', got {conv!r}")
    cols = raw.get("columns", {})
    if not isinstance(cols, dict) or not cols:
        raise MeasurementError(f"{source}: [columns]: expected a table quantity = channel")
    channels = {}
    for q, spec in cols.items():
        if q not in QUANTITIES:
            raise MeasurementError(
                f"{source}: columns.{q}: unknown quantity, expected one of {', '.join(QUANTITIES)}"
            )
        if isinstance(spec, str):
            spec = {"name": spec}
        if not isinstance(spec, dict) or not isinstance(spec.get("name"), str):
            raise MeasurementError(
                f"{source}: columns.{q}: expected a channel name or {{ name = ..., unit = ..., "
                f"sign = 1 or -1 }}, got {spec!r}"
            )
        bad = set(spec) - {"name", "unit", "sign"}
        if bad:
            raise MeasurementError(
                f"{source}: columns.{q}: unknown key {sorted(bad)[0]!r}, expected name, unit, sign"
            )
        default_sign = -1.0 if conv == "SAE" and q in SAE_FLIPPED else 1.0
        sign = spec.get("sign", default_sign)
        if sign not in (1, -1):
            raise MeasurementError(f"{source}: columns.{q}.sign: expected 1 or -1, got {sign!r}")
        unit = spec.get("unit")
        if unit is not None:
            unit_factor(str(unit), q, f"{source}: columns.{q}.unit")
        channels[q] = Channel(spec["name"], None if unit is None else str(unit), float(sign))
    delim = raw.get("delimiter", "auto")
    if delim not in DELIMITERS:
        raise MeasurementError(
            f"{source}: delimiter: expected ',', 'tab', 'space' or 'auto', got {delim!r}"
        )
    lines = {}
    for k, lo in (("header_line", 1), ("units_line", 0)):
        v = raw.get(k, lo)
        if not isinstance(v, int) or v < lo:
            raise MeasurementError(f"{source}: {k}: expected an integer >= {lo}, got {v!r}")
        lines[k] = v
    if lines["units_line"] and lines["units_line"] <= lines["header_line"]:
        raise MeasurementError(
            f"{source}: units_line: expected a line after header_line ({lines['header_line']}), "
            f"got {lines['units_line']}"
        )
    ignore = raw.get("ignore", [])
    if not isinstance(ignore, list) or not all(isinstance(i, str) for i in ignore):
        raise MeasurementError(f"{source}: ignore: expected a list of channel names")
    return ColumnMap(
        channels=channels, ignore=frozenset(i.lower() for i in ignore),
        header_line=lines["header_line"], units_line=lines["units_line"],
        delimiter=DELIMITERS[delim], source=source,
    )


def load_column_map(spec: str | Path) -> ColumnMap:
    """The map in TOML file ``spec``, or a preset by name (``"ttc"``).

    Raises
    ------
    MeasurementError
        Missing file, invalid TOML, unknown key, quantity, unit, preset, or a bad sign.
    """
    s = str(spec)
    if s.lower() in PRESETS and not Path(s).exists():
        return _parse({"preset": s.lower()}, f"preset {s.lower()!r}")
    p = Path(spec)
    try:
        raw = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise MeasurementError(
            f"{p}: file not found (--columns: a TOML map or a preset: {', '.join(PRESETS)})"
        ) from None
    except tomllib.TOMLDecodeError as err:
        raise MeasurementError(f"{p}: invalid TOML: {err}") from None
    return _parse(raw, str(p))
