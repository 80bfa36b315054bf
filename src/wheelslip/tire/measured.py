"""Measured tire data (a test rig's steady-state points) read from CSV, validated once.

One row per measured point, a header line with the column names (case-insensitive, SI units):

* ``fz`` (N, > 0), ``kappa`` (ISO slip, -), ``alpha`` (rad): required;
* ``fx``, ``fy`` (N, ISO-W): at least one of them;
* ``gamma`` (rad, default 0), ``vx`` (m/s, default 20), ``pressure`` (Pa; default the tire's
  INFLPRES), ``mz`` (N m, read, not fitted), ``rl`` (loaded radius, m: gives the unloaded
  radius of the fitted file), ``t`` (time, s, rows in time order) and ``temp`` (tread
  temperature, degC), which the rig filter (:mod:`wheelslip.tire.rigfilter`) uses: optional.

Other channel names, units and sign conventions (SAE): a column map
(:mod:`wheelslip.tire.columns`, ``--columns``). Every problem is one
:class:`~wheelslip.errors.MeasurementError` naming the file, the line and the column (a missing
or unmapped column, an empty or non-numeric cell, NaN or inf, a load <= 0, values whose size
says the unit is wrong: degrees given as radians, km/h as m/s, kN as N).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import MeasurementError
from .columns import ColumnMap, unit_factor

REQUIRED = ("fz", "kappa", "alpha")
FORCES = ("fx", "fy")
OPTIONAL = {"gamma": 0.0, "vx": 20.0, "pressure": math.nan}
#: Channels read when present, None when not (no default value).
CHANNELS = ("mz", "rl", "t", "temp")
KNOWN = (*REQUIRED, *FORCES, *OPTIONAL, *CHANNELS)


@dataclass(frozen=True)
class Measurements:
    """Measured points as float64 arrays of one length; ``fx``/``fy`` None if not measured."""

    fz: np.ndarray
    kappa: np.ndarray
    alpha: np.ndarray
    gamma: np.ndarray
    vx: np.ndarray
    pressure: np.ndarray  # NaN where not given (the tire's INFLPRES is used)
    fx: np.ndarray | None
    fy: np.ndarray | None
    source: str = ""
    mz: np.ndarray | None = None  # N m, read and plotted, not fitted (Mz is not modelled)
    rl: np.ndarray | None = None  # loaded radius (m), if measured
    #: the quantities the file had (None: every one, e.g. data made in code)
    given: frozenset[str] | None = None
    t: np.ndarray | None = None  # time (s), non-decreasing within a run
    temp: np.ndarray | None = None  # tread temperature (degC)
    #: run (file) of each point, 0, 1, ... (None: one run)
    run: np.ndarray | None = None

    def has(self, quantity: str) -> bool:
        """Whether ``quantity`` (``gamma``, ``vx``, ``pressure``, ...) was measured."""
        if quantity == "pressure" and np.all(np.isnan(self.pressure)):
            return False
        if quantity in ("fx", "fy", *CHANNELS):
            return getattr(self, quantity) is not None
        return self.given is None or quantity in self.given

    def __len__(self) -> int:
        return int(self.fz.shape[0])

    def subset(self, mask: np.ndarray) -> Measurements:
        """The points where ``mask`` is True."""

        def cut(a):
            return None if a is None else a[mask]

        return Measurements(
            self.fz[mask], self.kappa[mask], self.alpha[mask], self.gamma[mask], self.vx[mask],
            self.pressure[mask], cut(self.fx), cut(self.fy), self.source, cut(self.mz),
            cut(self.rl), self.given, cut(self.t), cut(self.temp), cut(self.run),
        )

    def runs(self) -> np.ndarray:
        """The run index of every point (zeros if the data are one run)."""
        return np.zeros(len(self), dtype=int) if self.run is None else self.run


def read_measurements(path: str | Path, columns: ColumnMap | None = None) -> Measurements:
    """Read and validate a CSV of measured points (see the module docstring); with
    ``columns`` (:func:`~wheelslip.tire.columns.load_column_map`) a file in another layout.

    Raises
    ------
    MeasurementError
        Missing file, no header, a missing required column or no force column, a column that is
        neither known nor mapped nor ignored, a unit that contradicts the map, a cell that is
        empty, not a number, NaN or inf, a load that is not > 0, or values in implausible units
        (slip angles beyond 1 rad, camber beyond 0.5 rad, |kappa| > 2, vx > 150 m/s, pressure
        outside 20 kPa-20 MPa, every load below 100 N).
    """
    p = Path(path)
    if p.suffix.lower() == ".mat":
        text = _mat_text(p, columns)
    else:
        try:
            text = p.read_text(encoding="utf-8-sig")
        except FileNotFoundError:
            raise MeasurementError(f"{p}: file not found") from None
        except UnicodeDecodeError as err:
            raise MeasurementError(f"{p}: not a text (UTF-8) CSV file: {err.reason}") from None
    lines = text.splitlines()
    hline = columns.header_line if columns is not None else 1
    uline = columns.units_line if columns is not None else 0
    if len(lines) < hline or not lines[hline - 1].strip():
        if columns is None and not text.strip():
            raise MeasurementError(f"{p}: empty file, expected a header line {','.join(KNOWN)}")
        if columns is None:  # leading blank lines before the header
            hline = next(i + 1 for i, line in enumerate(lines) if line.strip())
        else:
            raise MeasurementError(f"{p}:{hline}: expected the header line (channel names)")
    delim = "," if columns is None or p.suffix.lower() == ".mat" else columns.delimiter
    if delim is None:
        head = lines[hline - 1]
        delim = "\t" if "\t" in head else "," if "," in head else " "

    def split(line: str) -> list[str]:
        if delim == ",":
            return next(csv.reader([line]))
        return line.strip().split() if delim == " " else line.strip().split(delim)

    header_raw = [h.strip() for h in split(lines[hline - 1])]
    header = [h.lower() for h in header_raw]
    if len(set(header)) != len(header):
        dup = next(h for h in header_raw if header.count(h.lower()) > 1)
        raise MeasurementError(f"{p}:{hline}: column {dup!r} appears twice")
    file_units: list[str] | None = None
    if uline:
        if len(lines) < uline:
            raise MeasurementError(f"{p}:{uline}: expected the units line, got the end of file")
        file_units = [u.strip() for u in split(lines[uline - 1])]
        if len(file_units) != len(header):
            raise MeasurementError(
                f"{p}:{uline}: expected {len(header)} units (one per channel), got "
                f"{len(file_units)}"
            )
    chans = _channels(p, hline, header_raw, file_units, columns)
    body = [(i + 1, line) for i, line in enumerate(lines) if i + 1 > max(hline, uline)]
    body = [(n, line) for n, line in body if line.strip()]
    if not body:
        raise MeasurementError(f"{p}: no data rows after the header")
    col: dict[str, np.ndarray] = {}
    rows = [(n, split(line)) for n, line in body]
    for n, row in rows:
        if len(row) != len(header):
            raise MeasurementError(
                f"{p}:{n}: expected {len(header)} values ({','.join(header_raw)}), got {len(row)}"
            )
    for q, (j, factor, sign, label) in chans.items():
        vals = np.empty(len(rows))
        for i, (n, row) in enumerate(rows):
            cell = row[j]
            try:
                v = float(cell)
            except ValueError:
                raise MeasurementError(
                    f"{p}:{n}: column {label}: expected a number, got {cell.strip()!r}"
                ) from None
            if not math.isfinite(v):
                raise MeasurementError(
                    f"{p}:{n}: column {label}: expected a finite number, got {cell.strip()}"
                )
            vals[i] = v
        col[q] = sign * factor * vals
    _plausible(p, col, {q: c[3] for q, c in chans.items()}, [n for n, _ in rows], columns)
    n = len(rows)
    opt = {k: col.get(k, np.full(n, d)) for k, d in OPTIONAL.items()}
    return Measurements(
        fz=col["fz"], kappa=col["kappa"], alpha=col["alpha"], gamma=opt["gamma"], vx=opt["vx"],
        pressure=opt["pressure"], fx=col.get("fx"), fy=col.get("fy"), source=str(p),
        mz=col.get("mz"), rl=col.get("rl"), given=frozenset(col), t=col.get("t"),
        temp=col.get("temp"),
    )


def _mat_text(p: Path, columns: ColumnMap | None) -> str:
    """A MATLAB run file (the TTC ``.mat`` variant: one column vector per channel, a struct
    array ``channel`` with ``name`` and ``units``) as the text layout its map expects: the
    channel names on the map's header line, their units on its units line, comma-separated
    rows (line numbers in messages are those of this layout: row i on line i + header)."""
    from scipy.io import loadmat

    if not p.is_file():
        raise MeasurementError(f"{p}: file not found")
    try:
        raw = loadmat(str(p), squeeze_me=True, struct_as_record=False)
    except Exception as err:  # scipy raises ValueError, TypeError, ... for a foreign file
        raise MeasurementError(f"{p}: not a MATLAB .mat file ({err})") from None
    vecs = {k: np.asarray(v, dtype=float).ravel() for k, v in raw.items()
            if not k.startswith("__") and isinstance(v, np.ndarray) and v.dtype.kind in "fiu"
            and v.size > 1}
    if not vecs:
        raise MeasurementError(f"{p}: no channel (numeric column vector) in the .mat file")
    n = max(v.size for v in vecs.values())
    names = [k for k, v in vecs.items() if v.size == n]
    units: dict[str, str] = {}
    chan = raw.get("channel")
    for c in np.atleast_1d(chan) if chan is not None else []:
        name, unit = getattr(c, "name", None), getattr(c, "units", None)
        if isinstance(name, str):  # a struct array: one struct per channel
            units[name] = unit if isinstance(unit, str) else ""
        elif name is not None and unit is not None:  # one struct of name and unit lists
            for nm, un in zip(np.atleast_1d(name), np.atleast_1d(unit), strict=False):
                units[str(nm)] = str(un)
    hline = columns.header_line if columns is not None else 1
    uline = columns.units_line if columns is not None else 0
    out = [f"MATLAB run file {p.name}"] * max(hline, uline)
    out[hline - 1] = ",".join(names)
    if uline:
        missing = [k for k in names if k not in units]
        if missing:
            raise MeasurementError(
                f"{p}: no units for channel {missing[0]!r}: expected a struct array 'channel' "
                "with the name and units of every channel (the map has a units line)"
            )
        out[uline - 1] = ",".join(units[k] for k in names)
    rows = [",".join(repr(float(vecs[k][i])) for k in names) for i in range(n)]
    return "\n".join([*out, *rows]) + "\n"


def concat(parts: list[Measurements]) -> Measurements:
    """Several run files as one set of points (cornering and drive/brake runs together), each
    file a run (:attr:`Measurements.run`); an optional channel one file lacks takes the default
    there (``mz``, ``rl``, ``t``, ``temp``: dropped)."""
    if len(parts) == 1:
        return parts[0]

    def cat(name):
        vals = [getattr(m, name) for m in parts]
        return None if any(v is None for v in vals) else np.concatenate(vals)

    given = None
    if all(m.given is not None for m in parts):
        given = frozenset().union(*(m.given for m in parts if m.given is not None))
    def req(name: str) -> np.ndarray:
        return np.concatenate([getattr(m, name) for m in parts])

    runs, offset = [], 0
    for m in parts:
        r = m.runs()
        runs.append(r + offset)
        offset += int(r.max()) + 1 if r.size else 1
    return Measurements(
        req("fz"), req("kappa"), req("alpha"), req("gamma"), req("vx"), req("pressure"),
        cat("fx"), cat("fy"), " + ".join(m.source for m in parts), cat("mz"), cat("rl"), given,
        cat("t"), cat("temp"), np.concatenate(runs),
    )


def _channels(p, hline, header_raw, file_units, columns):
    """Quantity -> (column index, factor to SI, sign, label for messages) of a file."""
    header = [h.lower() for h in header_raw]
    out = {}
    if columns is None:
        for name in header:
            if name not in KNOWN:
                raise MeasurementError(
                    f"{p}:{hline}: unknown column {name!r}, expected columns among "
                    f"{', '.join(KNOWN)} (SI units; other names and units: --columns MAP)"
                )
        for name in header:
            out[name] = (header.index(name), 1.0, 1.0, repr(name))
    else:
        for h in header_raw:
            if columns.quantity_of(h) is None and h.lower() not in columns.ignore:
                raise MeasurementError(
                    f"{p}:{hline}: column {h!r} is not in the map {columns.source} (expected "
                    f"one of {', '.join(ch.name for ch in columns.channels.values())}, or "
                    "list it in ignore)"
                )
        for q, ch in columns.channels.items():
            if ch.name.lower() not in header:
                if q in REQUIRED or q in FORCES:
                    raise MeasurementError(
                        f"{p}:{hline}: missing column {ch.name!r} (mapped to {q} in "
                        f"{columns.source})"
                    )
                continue  # an optional quantity the file does not have
            j = header.index(ch.name.lower())
            label = f"{header_raw[j]!r} ({q})"
            unit = ch.unit
            if file_units is not None:
                fu = file_units[j]
                where = f"{p}:{columns.units_line}: column {label}"
                if unit is not None and unit_factor(fu, q, where) != unit_factor(unit, q, where):
                    raise MeasurementError(
                        f"{where}: the units line says {fu!r}, the map {columns.source} {unit!r}"
                    )
                unit = fu if unit is None else unit
            factor = 1.0 if unit is None else unit_factor(unit, q, f"{p}: column {label}")
            out[q] = (j, factor, ch.sign, label)
    for name in REQUIRED:
        if name not in out:
            raise MeasurementError(
                f"{p}:{hline}: missing column {name!r} (required: fz, kappa, alpha)"
            )
    if not any(f in out for f in FORCES):
        raise MeasurementError(f"{p}:{hline}: no force column, expected 'fx' and/or 'fy' (N)")
    return out


#: Largest plausible |value| (SI) and the likely mistake beyond it.
_LIMITS = {
    "alpha": (1.0, "rad", 'degrees? (map it with unit = "deg")'),
    "gamma": (0.5, "rad", 'degrees? (map it with unit = "deg")'),
    "kappa": (2.0, "", 'per cent? (map it with unit = "%")'),
    "vx": (150.0, "m/s", 'km/h? (map it with unit = "km/h")'),
}


def _plausible(p, col, label, line_of, columns) -> None:
    """Refuse loads <= 0 and values in an implausible unit (one line naming the column)."""
    bad = np.flatnonzero(col["fz"] <= 0.0)
    if bad.size:
        hint = ""
        if np.all(col["fz"] < 0.0):
            hint = " (all negative: SAE axes? --columns with convention = 'SAE')"
        raise MeasurementError(
            f"{p}:{line_of[bad[0]]}: column {label['fz']}: expected a load > 0 N, got "
            f"{float(col['fz'][bad[0]])!r}{hint}"
        )
    if np.max(col["fz"]) < 100.0:
        raise MeasurementError(
            f"{p}: column {label['fz']}: every load below 100 N (max {np.max(col['fz']):g}): "
            'kN? (map it with unit = "kN")'
        )
    for q, (lim, unit, hint) in _LIMITS.items():
        if q in col:
            i = int(np.argmax(np.abs(col[q])))
            if abs(col[q][i]) > lim:
                u = f" {unit}" if unit else ""
                raise MeasurementError(
                    f"{p}:{line_of[i]}: column {label[q]}: |{q}| = {abs(col[q][i]):g}{u}, "
                    f"expected <= {lim:g}{u}: {hint}"
                )
    if "rl" in col and not np.all((col["rl"] > 0.05) & (col["rl"] < 2.0)):
        i = int(np.argmax((col["rl"] <= 0.05) | (col["rl"] >= 2.0)))
        raise MeasurementError(
            f"{p}:{line_of[i]}: column {label['rl']}: loaded radius {col['rl'][i]:g} m, expected "
            '0.05-2 m: cm or mm? (map it with unit = "cm")'
        )
    if "t" in col and col["t"].size > 1 and np.any(np.diff(col["t"]) < 0.0):
        i = int(np.argmax(np.diff(col["t"]) < 0.0)) + 1
        raise MeasurementError(
            f"{p}:{line_of[i]}: column {label['t']}: time {col['t'][i]:g} s after "
            f"{col['t'][i - 1]:g} s, expected the rows in time order"
        )
    if "temp" in col and not np.all((col["temp"] > -60.0) & (col["temp"] < 400.0)):
        i = int(np.argmax((col["temp"] <= -60.0) | (col["temp"] >= 400.0)))
        raise MeasurementError(
            f"{p}:{line_of[i]}: column {label['temp']}: {col['temp'][i]:g} degC, expected "
            "-60 to 400 degC: kelvin or fahrenheit? (convert to degC)"
        )
    if "pressure" in col:
        i = int(np.argmax(np.abs(np.log(col["pressure"].clip(1e-30) / 2e5))))
        if not 2e4 <= col["pressure"][i] <= 2e7:
            raise MeasurementError(
                f"{p}:{line_of[i]}: column {label['pressure']}: {col['pressure'][i]:g} Pa, "
                'expected 2e4-2e7 Pa: kPa, bar or psi? (map it with unit = "kPa")'
            )


def write_measurements(m: Measurements, path: str | Path) -> None:
    """Write ``m`` as a CSV that :func:`read_measurements` reads back (for tests and examples)."""
    cols = {"fz": m.fz, "kappa": m.kappa, "alpha": m.alpha, "gamma": m.gamma, "vx": m.vx}
    if not np.all(np.isnan(m.pressure)):
        cols["pressure"] = m.pressure
    if m.fx is not None:
        cols["fx"] = m.fx
    if m.fy is not None:
        cols["fy"] = m.fy
    for name in CHANNELS:
        if getattr(m, name) is not None:
            cols[name] = getattr(m, name)
    lines = [",".join(cols)]
    lines += [",".join(repr(float(v)) for v in vals) for vals in zip(*cols.values(), strict=True)]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
