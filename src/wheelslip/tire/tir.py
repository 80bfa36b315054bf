"""Reading and writing MF-Tyre/Adams ``.tir`` property files.

Hand-written because no maintained Python library reads .tir files with the error reporting we need
(key + line number) and a lossless round trip of unknown keys; the format is simple INI-like text:

* ``[SECTION]`` headers; ``KEY = value`` lines; ``$`` starts a comment anywhere outside quotes,
  ``!`` a comment line; values are numbers or quoted strings (``'...'`` or ``"..."``);
* CRLF or LF line endings; other lines of a section (e.g. the ``[SHAPE]`` table) are kept verbatim;
* ``[UNITS]`` (LENGTH, FORCE, ANGLE, MASS, TIME, optionally PRESSURE) applies to the parameters that
  carry a physical dimension (radius, loads, stiffnesses, speeds, angle limits, masses, pressures);
  Magic Formula coefficients (P*, Q*, R*, S*, L*) are dimensionless by MF-Tyre convention and are
  never converted. Everything is converted to SI on reading and written back in SI.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import TireFileError

# ---- units --------------------------------------------------------------------------------------
_LENGTH = {
    "meter": 1.0, "meters": 1.0, "metre": 1.0, "m": 1.0, "mm": 1e-3, "millimeter": 1e-3,
    "millimeters": 1e-3, "millimetre": 1e-3, "cm": 1e-2, "centimeter": 1e-2, "centimeters": 1e-2,
    "km": 1e3, "kilometer": 1e3, "inch": 0.0254, "inches": 0.0254, "in": 0.0254, "foot": 0.3048,
    "feet": 0.3048, "ft": 0.3048,
}
_FORCE = {
    "newton": 1.0, "newtons": 1.0, "n": 1.0, "kn": 1e3, "kilonewton": 1e3, "kilonewtons": 1e3,
    "kgf": 9.80665, "kilogram_force": 9.80665, "lbf": 4.4482216152605,
    "pound_force": 4.4482216152605,
}
_ANGLE = {
    "radian": 1.0, "radians": 1.0, "rad": 1.0, "degree": math.pi / 180, "degrees": math.pi / 180,
    "deg": math.pi / 180,
}
_MASS = {
    "kg": 1.0, "kilogram": 1.0, "kilograms": 1.0, "g": 1e-3, "gram": 1e-3, "grams": 1e-3,
    "tonne": 1e3, "lbm": 0.45359237, "pound_mass": 0.45359237,
}
_TIME = {
    "second": 1.0, "seconds": 1.0, "sec": 1.0, "s": 1.0, "millisecond": 1e-3, "ms": 1e-3,
    "minute": 60.0, "min": 60.0, "hour": 3600.0,
}
_PRESSURE = {
    "pascal": 1.0, "pa": 1.0, "kpa": 1e3, "kilopascal": 1e3, "mpa": 1e6, "bar": 1e5,
    "psi": 6894.757293168,
}
UNIT_TABLES = {
    "LENGTH": _LENGTH, "FORCE": _FORCE, "ANGLE": _ANGLE, "MASS": _MASS, "TIME": _TIME,
    "PRESSURE": _PRESSURE,
}
SI_UNITS = {
    "LENGTH": "meter", "FORCE": "newton", "ANGLE": "radians", "MASS": "kg", "TIME": "second",
}

#: Physical dimension of the dimensional keys of the .tir format (all other keys: none).
KEY_DIMENSION: dict[str, str] = {
    **{k: "length" for k in ("UNLOADED_RADIUS", "WIDTH", "RIM_RADIUS", "RIM_WIDTH",
                             "BOTTOM_OFFST")},
    **{k: "force" for k in ("FNOMIN", "FZMIN", "FZMAX")},
    **{k: "stiffness" for k in ("VERTICAL_STIFFNESS", "LONGITUDINAL_STIFFNESS",
                                "LATERAL_STIFFNESS", "BOTTOM_STIFF")},
    **{k: "damping" for k in ("VERTICAL_DAMPING", "KVLOW0")},
    **{k: "speed" for k in ("LONGVL", "VXLOW")},
    **{k: "angle" for k in ("ALPMIN", "ALPMAX", "CAMMIN", "CAMMAX")},
    **{k: "mass" for k in ("MASS", "BELT_MASS", "MBELT")},
    **{k: "inertia" for k in ("IXX", "IYY", "BELT_IXX", "BELT_IYY")},
    **{k: "pressure" for k in ("INFLPRES", "NOMPRES", "PRESMIN", "PRESMAX")},
}


def dimension_factor(dim: str, units: dict[str, float]) -> float:
    """SI conversion factor of a physical dimension given the base-unit factors of a file."""
    L, F, A, M, T = (units[k] for k in ("LENGTH", "FORCE", "ANGLE", "MASS", "TIME"))
    return {
        "none": 1.0,
        "length": L,
        "force": F,
        "stiffness": F / L,
        "damping": F * T / L,
        "speed": L / T,
        "angle": A,
        "mass": M,
        "inertia": M * L * L,
        "pressure": units.get("PRESSURE", F / (L * L)),
    }[dim]


# ---- parsed file --------------------------------------------------------------------------------
@dataclass
class TirEntry:
    """One ``KEY = value`` line (value in SI if the key is dimensional) or a verbatim line."""

    key: str | None  # None for verbatim lines (tables, text)
    value: float | str  # the verbatim text for verbatim lines
    comment: str = ""
    line: int = 0
    quoted: bool = False


@dataclass
class TirFile:
    """A parsed .tir file: ordered sections of entries, values converted to SI."""

    path: str
    sections: list[tuple[str, list[TirEntry]]] = field(default_factory=list)
    section_line: dict[str, int] = field(default_factory=dict)
    n_lines: int = 0

    def values(self) -> dict[str, float | str]:
        """All ``KEY -> value`` pairs (later duplicates win)."""
        return {e.key: e.value for _, es in self.sections for e in es if e.key is not None}

    def lines(self) -> dict[str, int]:
        """Line number of every key."""
        return {e.key: e.line for _, es in self.sections for e in es if e.key is not None}


_SECTION = re.compile(r"^\s*\[([^\]]+)\]")
_KEYVAL = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*)$")
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eEdD][+-]?\d+)?$")


def _split_comment(text: str) -> tuple[str, str]:
    """Split ``value $comment`` at the first ``$`` outside quotes."""
    quote = ""
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = ""
        elif ch in "'\"":
            quote = ch
        elif ch == "$":
            return text[:i].strip(), text[i + 1 :].strip()
    return text.strip(), ""


def read_tir_file(path: str | Path) -> TirFile:
    """Parse a .tir file into sections and SI values.

    Raises
    ------
    TireFileError
        Missing file, a value that is neither a number nor a quoted string, an unknown unit.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise TireFileError(f"{p}: file not found") from None
    text = raw.decode("utf-8", errors="replace")
    lines = text.splitlines()
    tf = TirFile(path=str(p), n_lines=len(lines))
    current: list[TirEntry] = []
    tf.sections.append(("", current))
    for lineno, line in enumerate(lines, start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("$") or stripped.startswith("!"):
            continue
        m = _SECTION.match(stripped)
        if m:
            name = m.group(1).strip().upper()
            current = []
            tf.sections.append((name, current))
            tf.section_line.setdefault(name, lineno)
            continue
        m = _KEYVAL.match(stripped)
        if not m:
            current.append(TirEntry(None, line.rstrip(), line=lineno))
            continue
        key = m.group(1).upper()
        val_s, comment = _split_comment(m.group(2))
        if "!" in val_s and not val_s.startswith(("'", '"')):
            val_s = val_s.split("!", 1)[0].strip()
        if len(val_s) >= 2 and val_s[0] in "'\"" and val_s[-1] == val_s[0]:
            current.append(TirEntry(key, val_s[1:-1], comment, lineno, quoted=True))
        elif _NUMBER.match(val_s):
            num = float(val_s.replace("d", "e").replace("D", "e"))
            current.append(TirEntry(key, num, comment, lineno))
        else:
            raise TireFileError(
                f"{p}:{lineno}: {key}: expected a number or a quoted string, got {val_s!r}"
            )
    tf.sections = [(n, es) for n, es in tf.sections if n or es]
    _convert_units(tf)
    return tf


def _convert_units(tf: TirFile) -> None:
    units = {"LENGTH": 1.0, "FORCE": 1.0, "ANGLE": 1.0, "MASS": 1.0, "TIME": 1.0}
    for name, entries in tf.sections:
        if name != "UNITS":
            continue
        for e in entries:
            if e.key is None:
                continue
            table = UNIT_TABLES.get(e.key)
            if table is None:
                continue
            unit = str(e.value).strip().lower()
            if unit not in table:
                raise TireFileError(
                    f"{tf.path}:{e.line}: {e.key}: unknown unit {e.value!r}, expected one of "
                    f"{', '.join(sorted(table))}"
                )
            units[e.key] = table[unit]
    for name, entries in tf.sections:
        if name == "UNITS":
            for e in entries:
                if e.key in SI_UNITS:
                    e.value = SI_UNITS[e.key]
                elif e.key == "PRESSURE":
                    e.value = "pascal"
            continue
        for e in entries:
            if e.key is None or not isinstance(e.value, float):
                continue
            dim = KEY_DIMENSION.get(e.key, "none")
            if dim != "none":
                e.value = e.value * dimension_factor(dim, units)


def _fmt(value: float | str | None, quoted: bool) -> str:
    if isinstance(value, str):
        return f"'{value}'" if quoted or not _NUMBER.match(value) else value
    if value is None:
        return "''"
    if float(value).is_integer() and abs(value) < 1e15:
        return str(int(value))
    return repr(float(value))


def write_tir_file(tf: TirFile, path: str | Path, header: str = "") -> None:
    """Write ``tf`` (SI values) to ``path`` with an SI ``[UNITS]`` section, LF line endings."""
    out: list[str] = []
    if header:
        out.extend(f"$ {h}".rstrip() for h in header.splitlines())
    for name, entries in tf.sections:
        if name:
            out.append(f"${'-' * 60}{name.lower()}")
            out.append(f"[{name}]")
        for e in entries:
            if e.key is None:
                out.append(str(e.value))
                continue
            s = f"{e.key:<25s}= {_fmt(e.value, e.quoted)}"
            if e.comment:
                s = f"{s:<45s} ${e.comment}"
            out.append(s)
    Path(path).write_text("\n".join(out) + "\n", encoding="utf-8")
