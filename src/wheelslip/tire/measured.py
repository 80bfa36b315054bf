"""Measured tire data (a test rig's steady-state points) read from CSV, validated once.

One row per measured point, a header line with the column names (case-insensitive, SI units):

* ``fz`` (N, > 0), ``kappa`` (ISO slip, -), ``alpha`` (rad): required;
* ``fx``, ``fy`` (N, ISO-W): at least one of them;
* ``gamma`` (rad, default 0), ``vx`` (m/s, default 20), ``pressure`` (Pa, MF 6.x only; default
  the tire's INFLPRES): optional.

Units other than SI are not converted: convert before (degrees to rad, kN to N, bar to Pa).
Every problem is one :class:`~wheelslip.errors.MeasurementError` naming the file, the line and
the column (a missing column, an empty or non-numeric cell, NaN or inf, a load <= 0).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import MeasurementError

REQUIRED = ("fz", "kappa", "alpha")
FORCES = ("fx", "fy")
OPTIONAL = {"gamma": 0.0, "vx": 20.0, "pressure": math.nan}
KNOWN = (*REQUIRED, *FORCES, *OPTIONAL)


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

    def __len__(self) -> int:
        return int(self.fz.shape[0])

    def subset(self, mask: np.ndarray) -> Measurements:
        """The points where ``mask`` is True."""

        def cut(a):
            return None if a is None else a[mask]

        return Measurements(
            self.fz[mask], self.kappa[mask], self.alpha[mask], self.gamma[mask], self.vx[mask],
            self.pressure[mask], cut(self.fx), cut(self.fy), self.source,
        )  # fmt: skip


def read_measurements(path: str | Path) -> Measurements:
    """Read and validate a CSV of measured points (see the module docstring).

    Raises
    ------
    MeasurementError
        Missing file, no header, a missing required column or no force column, an unknown
        column, a cell that is empty, not a number, NaN or inf, or a load that is not > 0.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise MeasurementError(f"{p}: file not found") from None
    except UnicodeDecodeError as err:
        raise MeasurementError(f"{p}: not a text (UTF-8) CSV file: {err.reason}") from None
    rows = list(csv.reader(line for line in text.splitlines() if line.strip()))
    if not rows:
        raise MeasurementError(f"{p}: empty file, expected a header line {','.join(KNOWN)}")
    header = [h.strip().lower() for h in rows[0]]
    for name in header:
        if name not in KNOWN:
            raise MeasurementError(
                f"{p}:1: unknown column {name!r}, expected columns among {', '.join(KNOWN)} "
                "(SI units)"
            )
    if len(set(header)) != len(header):
        dup = next(h for h in header if header.count(h) > 1)
        raise MeasurementError(f"{p}:1: column {dup!r} appears twice")
    for name in REQUIRED:
        if name not in header:
            raise MeasurementError(f"{p}:1: missing column {name!r} (required: fz, kappa, alpha)")
    if not any(f in header for f in FORCES):
        raise MeasurementError(f"{p}:1: no force column, expected 'fx' and/or 'fy' (N)")
    if len(rows) < 2:
        raise MeasurementError(f"{p}: no data rows after the header")
    data = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:]):
        line = i + 2
        if len(row) != len(header):
            raise MeasurementError(
                f"{p}:{line}: expected {len(header)} values ({','.join(header)}), got {len(row)}"
            )
        for j, cell in enumerate(row):
            try:
                v = float(cell)
            except ValueError:
                raise MeasurementError(
                    f"{p}:{line}: column {header[j]!r}: expected a number, got {cell.strip()!r}"
                ) from None
            if not math.isfinite(v):
                raise MeasurementError(
                    f"{p}:{line}: column {header[j]!r}: expected a finite number, "
                    f"got {cell.strip()}"
                )
            data[i, j] = v
    col = {name: data[:, header.index(name)] for name in header}
    bad = np.flatnonzero(col["fz"] <= 0.0)
    if bad.size:
        raise MeasurementError(
            f"{p}:{bad[0] + 2}: column 'fz': expected a load > 0 N, got {col['fz'][bad[0]]!r}"
        )
    n = data.shape[0]
    opt = {k: col.get(k, np.full(n, d)) for k, d in OPTIONAL.items()}
    return Measurements(
        fz=col["fz"], kappa=col["kappa"], alpha=col["alpha"], gamma=opt["gamma"], vx=opt["vx"],
        pressure=opt["pressure"], fx=col.get("fx"), fy=col.get("fy"), source=str(p),
    )  # fmt: skip


def write_measurements(m: Measurements, path: str | Path) -> None:
    """Write ``m`` as a CSV that :func:`read_measurements` reads back (for tests and examples)."""
    cols = {"fz": m.fz, "kappa": m.kappa, "alpha": m.alpha, "gamma": m.gamma, "vx": m.vx}
    if not np.all(np.isnan(m.pressure)):
        cols["pressure"] = m.pressure
    if m.fx is not None:
        cols["fx"] = m.fx
    if m.fy is not None:
        cols["fy"] = m.fy
    lines = [",".join(cols)]
    lines += [",".join(repr(float(v)) for v in vals) for vals in zip(*cols.values(), strict=True)]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
