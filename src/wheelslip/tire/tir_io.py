""".tir files <-> tires: :func:`load` (any supported version, the matching class) and
:func:`save` (SI units, the read file's layout and comments kept)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import TireFileError
from . import coefficients as C
from .magic_formula import MF6_FITTYP, SUPPORTED_FITTYP, MagicFormula52
from .mf61 import MagicFormula61
from .tir import SI_UNITS, TirEntry, TirFile, read_tir_file, write_tir_file


def _fmt_fit(fit: object) -> str:
    return str(int(fit)) if isinstance(fit, float) and fit.is_integer() else repr(fit)


def _class_for(fit: object) -> type[MagicFormula52] | None:
    """The class that evaluates FITTYP ``fit`` (a float read from a file), or None."""
    if not isinstance(fit, float):
        return None
    if fit in SUPPORTED_FITTYP:
        return MagicFormula52
    if fit in MF6_FITTYP:
        return MagicFormula61
    return None


def load(path: str | Path, cls: type[MagicFormula52] = MagicFormula52) -> MagicFormula52:
    """Read a .tir file; values are converted to SI.

    With ``cls = MagicFormula52`` (the default) every supported version is read and the matching
    class returned (a :class:`MagicFormula61`, a subclass, for FITTYP 61/62); with
    ``cls = MagicFormula61`` only MF 6.1/6.2 files are.

    Raises
    ------
    TireFileError
        Missing file or required coefficient, non-numeric value, unknown unit, or a FITTYP
        that is not 6/21 (MF 5.2), 61 (MF 6.1) or 62 (MF 6.2) or not read by this class.
    """
    tf = read_tir_file(path)
    vals = tf.values()
    lines = tf.lines()
    label = Path(path).name
    fit = vals.get("FITTYP", float(cls.DEFAULT_FITTYP))
    target = _class_for(fit)
    if target is None or not issubclass(target, cls):
        line = lines.get("FITTYP", tf.n_lines)
        raise TireFileError(
            f"{tf.path}:{line}: FITTYP = {_fmt_fit(fit)}: {cls._fittyp_hint(fit)}"
        )
    for key in C.required_for(int(fit)):
        if key not in vals:
            sec = C.SECTION[key]
            if sec in tf.section_line:
                where = f"{tf.section_line[sec]}"
                what = f"not found in section [{sec}] starting at line {where}"
            else:
                where = f"{tf.n_lines}"
                what = f"and no section [{sec}] up to the last line {where}"
            raise TireFileError(f"{tf.path}:{where}: missing required coefficient {key} {what}")
    for key in C.NAMES:
        if key in vals and not isinstance(vals[key], float):
            raise TireFileError(
                f"{tf.path}:{lines[key]}: {key}: expected a number, got {vals[key]!r}"
            )
    return target(vals, name=label, _layout=tf)


#: Sections of the .tir keys the model does not use but a fitted file sets (ranges, dimensions).
EXTRA_SECTION = {
    "FZMIN": "VERTICAL_FORCE_RANGE", "FZMAX": "VERTICAL_FORCE_RANGE",
    "KPUMIN": "LONG_SLIP_RANGE", "KPUMAX": "LONG_SLIP_RANGE",
    "ALPMIN": "SLIP_ANGLE_RANGE", "ALPMAX": "SLIP_ANGLE_RANGE",
    "CAMMIN": "INCLINATION_ANGLE_RANGE", "CAMMAX": "INCLINATION_ANGLE_RANGE",
    "PRESMIN": "INFLATION_PRESSURE_RANGE", "PRESMAX": "INFLATION_PRESSURE_RANGE",
    "WIDTH": "DIMENSION", "RIM_RADIUS": "DIMENSION",
}


def save(
    tire: MagicFormula52, path: str | Path, header: str = "",
    comments: dict[str, str] | None = None,
) -> None:
    """Write ``tire`` as a .tir file (SI units, LF endings) that :func:`load` reads back equal;
    ``header`` as ``$`` comment lines on top, ``comments`` (key -> text) replace the comments
    of those keys."""
    comments = comments or {}
    own = C.names_for(tire.fittyp)
    vals: dict[str, Any] = {**tire._extra, **{k: tire._coef[k] for k in own}}
    written: set[str] = set()
    sections: list[tuple[str, list[TirEntry]]] = []
    layout = tire._layout
    if layout is not None:
        for sec, entries in layout.sections:
            new_entries = []
            for e in entries:
                if e.key is None or sec == "UNITS":
                    # [UNITS] keys (already SI names) share names with data keys: [INERTIA]
                    # MASS of MF 6.x files; they are written as read
                    new_entries.append(e)
                    continue
                if e.key in written:
                    continue
                new_entries.append(TirEntry(
                    e.key, vals.get(e.key, e.value), comments.get(e.key, e.comment), e.line,
                    e.quoted,
                ))
                written.add(e.key)
            sections.append((sec, new_entries))
    names = [s for s, _ in sections]
    if "UNITS" not in names:
        units = [TirEntry(k, v, quoted=True) for k, v in SI_UNITS.items()]
        sections.insert(0, ("UNITS", units))
        names.insert(0, "UNITS")
        written.update(SI_UNITS)
    for key in [*own, *vals]:
        if key in written:
            continue
        sec = C.SECTION.get(key, EXTRA_SECTION.get(key, "WHEELSLIP_EXTRA"))
        if sec not in names:
            sections.append((sec, []))
            names.append(sec)
        desc = comments.get(key, next((s[4] for s in C.SPEC if s[1] == key), ""))
        val = vals[key]
        sections[names.index(sec)][1].append(
            TirEntry(key, val, desc, quoted=isinstance(val, str))
        )
        written.add(key)
    write_tir_file(TirFile(path=str(path), sections=sections), path, header=header)
