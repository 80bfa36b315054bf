"""The tested tire's dimensions, nominal values and ranges, from the data and the options.

``wheelslip tire fit`` writes a file that describes the tire on the rig, not the start file:
:func:`tested_tire` sets, before the fit,

* ``FNOMIN``: ``--fnomin``, else the data's nominal load (:func:`nominal_load`);
* ``FZMIN``/``FZMAX``, ``KPUMIN``/``KPUMAX``, ``ALPMIN``/``ALPMAX``, ``CAMMIN``/``CAMMAX``: the
  data's ranges of load, longitudinal slip, slip angle and camber (no camber channel: 0);
* ``LONGVL``: the data's speed (median of ``vx``);
* MF 6.x: ``NOMPRES`` (= ``INFLPRES``) the data's nominal pressure (the median pressure level,
  the lower one of an even count), ``PRESMIN``/``PRESMAX`` the pressures' range;
* ``UNLOADED_RADIUS``: ``--radius``, else a loaded-radius channel (``rl``) extrapolated to no
  load (a straight line through rl over Fz); ``WIDTH``, ``RIM_RADIUS``: ``--width``,
  ``--rim-radius``.

FNOMIN and NOMPRES normalise the Magic Formula (``dfz = (Fz - Fz0) / Fz0``, ``dpi = (p - p0) /
p0``): they are set before the fit, so the fitted coefficients mean what the file says. The
unloaded radius does not enter the steady-state Fx, Fy. The coefficients the fit does not set
(rolling radius, relaxation lengths, rolling resistance) are carried over to the new FNOMIN and
LONGVL so that they describe what they did in the start file (:func:`renormalised`), the
pressure coefficients (MF 6.x) to the new NOMPRES so that the start file's forces at every
pressure stay the same (:func:`repressurised`, exact; one warning line says so). What the
data cannot give and no option sets keeps the start file's value and is named in
:attr:`TestedTire.warnings` (one line); the source of every value is in
:attr:`TestedTire.sources` and in the written file's header.

An MF 5.2 fit of data with a pressure column is made at the data's pressure (``pressure``, or
the nominal one): the points at other pressures are left out, with a warning.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError, MeasurementError
from .fit import LOAD_LEVEL_TOL, MIN_SWEEP, PURE_TOL, level_index
from .magic_formula import MF6_FITTYP, MagicFormula52
from .measured import Measurements

#: Pressures within this many Pa are one level.
PRESSURE_LEVEL_TOL = 2000.0


@dataclass(frozen=True)
class TestedTire:
    """The start tire with the tested tire's values, the data to fit, and where each came from."""

    __test__ = False  # not a pytest class

    tire: MagicFormula52
    data: Measurements
    #: key -> where its value came from ("data: ...", "--radius", "start file ...")
    sources: dict[str, str] = field(default_factory=dict)
    #: one-line warnings (values kept from the start file, points left out)
    warnings: list[str] = field(default_factory=list)

    def header(self) -> str:
        """The written file's header comment: one line per value and its source."""
        lines = [f"Fitted by wheelslip tire fit (MF {self.tire.version}) to {self.data.source}",
                 "Values and where they came from:"]
        for k, why in self.sources.items():
            v = self.tire._coef.get(k, self.tire._extra.get(k))
            lines.append(f"  {k} = {v:.6g}: {why}" if isinstance(v, float) else f"  {k}: {why}")
        return "\n".join(lines)


def _lower_median(levels: np.ndarray) -> float:
    """The median of sorted ``levels``; of an even count the lower middle one (a tested level)."""
    return float(levels[(levels.size - 1) // 2])


def nominal_load(fz: np.ndarray) -> float:
    """The data's nominal load (N): the median load level (levels: loads within 2 % of the
    largest are one), the lower middle level of an even count, so that FNOMIN is a tested
    load (loads 0.5, 1, 1.5, 2 x Fz0 give Fz0)."""
    _, centres = level_index(np.asarray(fz, dtype=float), LOAD_LEVEL_TOL * float(np.max(fz)))
    return _lower_median(centres)


def renormalised(tire: MagicFormula52, fnomin: float, longvl: float) -> MagicFormula52:
    """``tire`` at nominal load ``fnomin`` and nominal speed ``longvl`` with the coefficients
    the fit does not touch changed so that what they describe stays the same: the effective
    rolling radius (BREFF, DREFF, Q_V1, the vertical stiffness), the relaxation lengths (MF 5.2:
    PTX1-3, PTY2; MF 6.x: the carcass stiffnesses' load terms) and the rolling resistance (QSY).
    The Magic Formula's force coefficients are left as they are (the fit sets them)."""
    c = dict(tire.coefficients)
    a = fnomin / c["FNOMIN"]
    g = longvl / c["LONGVL"]
    b = a - 1.0
    mf6 = tire.fittyp in MF6_FITTYP
    out: dict[str, float] = {"FNOMIN": fnomin, "LONGVL": longvl}
    if not c["VERTICAL_STIFFNESS"] > 0.0:  # keep Cz (its fallbacks scale with FNOMIN)
        q = c["Q_FZ1"] if c["Q_FZ1"] > 0.0 else 1.0 / 0.03
        out["VERTICAL_STIFFNESS"] = q * c["FNOMIN"] / c["UNLOADED_RADIUS"]
    out["BREFF"], out["DREFF"], out["Q_V1"] = c["BREFF"] * a, c["DREFF"] / a, c["Q_V1"] * g * g
    if mf6:
        for base, p1, p2 in (("LONGITUDINAL_STIFFNESS", "PCFX1", "PCFX2"),
                             ("LATERAL_STIFFNESS", "PCFY1", "PCFY2")):
            k = 1.0 + c[p1] * b + c[p2] * b * b
            out[base] = c[base] * k
            out[p1] = (c[p1] * a + 2.0 * c[p2] * a * b) / k
            out[p2] = c[p2] * a * a / k
        f = a ** (c["QSY7"] - 1.0)
        out.update(QSY1=f * c["QSY1"], QSY2=f * c["QSY2"] * a, QSY3=f * c["QSY3"] * g,
                   QSY4=f * c["QSY4"] * g**4, QSY5=f * c["QSY5"], QSY6=f * c["QSY6"] * a)
    else:
        e = math.exp(-c["PTX3"] * b)
        out.update(PTX1=a * e * (c["PTX1"] + c["PTX2"] * b), PTX2=a * a * e * c["PTX2"],
                   PTX3=a * c["PTX3"], PTY2=c["PTY2"] / a, QSY2=c["QSY2"] * a,
                   QSY3=c["QSY3"] * g, QSY4=c["QSY4"] * g**4)
    return tire.with_coefficients(**out)


#: MF 6.x pressure factors ``1 + c1 dpi + c2 dpi^2`` (c2 None: linear) and the coefficients
#: they multiply (3rd ed. 4.E13, 4.E15, 4.E23, 4.E25, 4.E30; Cz: Besselink et al. 2010 eq. 5;
#: the carcass stiffnesses Cx, Cy).
PRESSURE_FACTORS = (
    ("PPX1", "PPX2", ("PKX1", "PKX2")), ("PPX3", "PPX4", ("PDX1", "PDX2")),
    ("PPY1", None, ("PKY1",)), ("PPY2", None, ("PKY2", "PKY5")),
    ("PPY3", "PPY4", ("PDY1", "PDY2")), ("PPY5", None, ("PKY6", "PKY7")),
    ("PFZ1", None, ("VERTICAL_STIFFNESS",)), ("PCFX3", None, ("LONGITUDINAL_STIFFNESS",)),
    ("PCFY3", None, ("LATERAL_STIFFNESS",)),
)


def repressurised(tire: MagicFormula52, nompres: float) -> MagicFormula52:
    """MF 6.x ``tire`` with nominal pressure ``nompres`` (Pa, INFLPRES the same) and the same
    forces and vertical stiffness at every inflation pressure: each pressure factor ``1 + c1 x
    + c2 x^2`` (``x = (p - p0) / p0``) is a polynomial in p, so it is exactly ``f0 (1 + a1 y +
    a2 y^2)`` with ``y = (p - p1) / p1``, ``r = p1 / p0``, ``x0 = r - 1``, ``f0 = 1 + c1 x0 +
    c2 x0^2``, ``a1 = r (c1 + 2 c2 x0) / f0``, ``a2 = c2 r^2 / f0``, and ``f0`` goes into the
    coefficients the factor multiplies; the rolling resistance's ``(p / p0)^QSY8`` puts
    ``r^QSY8`` into QSY1-6. A stiffness the tire derives (VERTICAL_STIFFNESS 0) is set to its
    derived value first. MF 5.2: unchanged."""
    if tire.fittyp not in MF6_FITTYP:
        return tire
    c = dict(tire.coefficients)
    r = nompres / c["NOMPRES"]
    x0 = r - 1.0
    out: dict[str, float] = {"NOMPRES": nompres, "INFLPRES": nompres}
    if not c["VERTICAL_STIFFNESS"] > 0.0:
        q = c["Q_FZ1"] if c["Q_FZ1"] > 0.0 else 1.0 / 0.03
        c["VERTICAL_STIFFNESS"] = q * c["FNOMIN"] / c["UNLOADED_RADIUS"]
    for k1, k2, bases in PRESSURE_FACTORS:
        c1, c2 = c[k1], (c[k2] if k2 is not None else 0.0)
        f0 = 1.0 + c1 * x0 + c2 * x0 * x0
        out[k1] = r * (c1 + 2.0 * c2 * x0) / f0
        if k2 is not None:
            out[k2] = c2 * r * r / f0
        for b in bases:
            out[b] = c[b] * f0
    for k in ("QSY1", "QSY2", "QSY3", "QSY4", "QSY5", "QSY6"):
        out[k] = c[k] * r ** c["QSY8"]
    return tire.with_coefficients(**out)


def _positive(name: str, value: float | None, lo: float, hi: float, unit: str) -> None:
    if value is not None and not (math.isfinite(value) and lo <= value <= hi):
        raise ConfigError(f"{name}: expected {lo:g}-{hi:g} {unit}, got {value!r}")


def _unloaded_radius(m: Measurements) -> float | None:
    """R0 (m) from a loaded-radius channel: a straight line rl = R0 - Fz / Cz at small slip."""
    if m.rl is None:
        return None
    small = (np.abs(m.kappa) <= 0.02) & (np.abs(m.alpha) <= math.radians(2.0))
    if np.count_nonzero(small) < 2 or np.ptp(m.fz[small]) <= 0.0:
        small = np.ones(len(m), dtype=bool)
    if np.ptp(m.fz[small]) <= 0.0:
        return float(np.median(m.rl))
    slope, r0 = np.polyfit(m.fz[small], m.rl[small], 1)
    return float(r0)


def tested_tire(
    start: MagicFormula52,
    data: Measurements,
    fnomin: float | None = None,
    radius: float | None = None,
    width: float | None = None,
    rim_radius: float | None = None,
    pressure: float | None = None,
) -> TestedTire:
    """``start`` with the tested tire's nominal values, ranges and dimensions (module docstring).

    Raises
    ------
    ConfigError
        An option out of its range (``--fnomin`` 100 N-100 kN, ``--radius`` 0.05-2 m,
        ``--width`` 0.02-1 m, ``--rim-radius`` 0.02-2 m and below the radius, ``--pressure``
        20 kPa-20 MPa, and for MF 5.2 one of the data's pressures).
    MeasurementError
        One load level only (no load dependence, no load range), or no longitudinal sweep
        (fewer than ``MIN_SWEEP`` kappa values at alpha = 0 with fx: no optimal slip).
    """
    _positive("--fnomin", fnomin, 100.0, 1e5, "N")
    _positive("--radius", radius, 0.05, 2.0, "m")
    _positive("--width", width, 0.02, 1.0, "m")
    _positive("--rim-radius", rim_radius, 0.02, 2.0, "m")
    _positive("--pressure", pressure, 2e4, 2e7, "Pa")
    _, loads = level_index(data.fz, LOAD_LEVEL_TOL * float(np.max(data.fz)))
    if loads.size < 2:
        raise MeasurementError(
            f"{data.source}: one load level only ({loads[0]:.0f} N): the fit needs two or more "
            "loads (the load dependence, FNOMIN and the load range come from them)"
        )
    pure_x = np.abs(data.alpha) <= PURE_TOL
    n_k = level_index(data.kappa[pure_x], 1e-4)[1].size if data.fx is not None else 0
    if n_k < MIN_SWEEP:
        raise MeasurementError(
            f"{data.source}: no longitudinal sweep: expected fx at {MIN_SWEEP} or more distinct "
            f"'kappa' values at alpha = 0 (the optimal slip comes from it), got {n_k}"
        )
    sources: dict[str, str] = {}
    warn: list[str] = []
    kept: list[str] = []
    vals: dict[str, float] = {}
    mf6 = start.fittyp in MF6_FITTYP

    # pressure: MF 6.x normalises with NOMPRES; MF 5.2 has none (fit at one pressure)
    if data.has("pressure"):
        _, levels = level_index(data.pressure, PRESSURE_LEVEL_TOL)
        if mf6:
            p0 = _lower_median(levels) if pressure is None else pressure
            vals["NOMPRES"] = vals["INFLPRES"] = p0
            sources["NOMPRES"] = ("--pressure" if pressure is not None else
                                  f"data: median of {levels.size} pressure level(s)")
            sources["INFLPRES"] = "= NOMPRES"
            vals["PRESMIN"], vals["PRESMAX"] = float(levels[0]), float(levels[-1])
            sources["PRESMIN"] = sources["PRESMAX"] = "data: range of the pressures"
        else:
            p_fit = _lower_median(levels) if pressure is None else pressure
            if np.min(np.abs(levels - p_fit)) > PRESSURE_LEVEL_TOL:
                raise ConfigError(
                    f"--pressure: expected one of the data's pressures "
                    f"({', '.join(f'{v:.0f}' for v in levels)} Pa), got {pressure!r}"
                )
            at = np.abs(data.pressure - p_fit) <= PRESSURE_LEVEL_TOL
            left = int(np.count_nonzero(~at))
            data = data.subset(at)
            data = dataclasses.replace(data, pressure=np.full(len(data), np.nan))
            warn.append(
                f"MF 5.2 has no inflation pressure: fitted at the data's {p_fit / 1e3:.0f} kPa"
                + (f", {left} points at other pressures left out" if left else "")
            )
    elif pressure is not None:
        if mf6:
            vals["NOMPRES"] = vals["INFLPRES"] = pressure
            sources["NOMPRES"] = "--pressure"
            sources["INFLPRES"] = "= NOMPRES"
        else:
            raise ConfigError("--pressure: an MF 5.2 fit has no inflation pressure")
    elif mf6:
        kept.append(f"NOMPRES {start['NOMPRES'] / 1e3:g} kPa (no pressure column)")
        sources["NOMPRES"] = "start file (no pressure column)"

    if fnomin is not None:
        vals["FNOMIN"], sources["FNOMIN"] = fnomin, "--fnomin"
    else:
        vals["FNOMIN"] = nominal_load(data.fz)
        sources["FNOMIN"] = (
            f"data: median of the {loads.size} load levels "
            f"{', '.join(f'{v:.0f}' for v in loads)} N"
        )
    for lo, hi, q, what in (("FZMIN", "FZMAX", "fz", "loads"),
                            ("KPUMIN", "KPUMAX", "kappa", "longitudinal slips"),
                            ("ALPMIN", "ALPMAX", "alpha", "slip angles"),
                            ("CAMMIN", "CAMMAX", "gamma", "cambers")):
        x = getattr(data, q)
        vals[lo], vals[hi] = float(np.min(x)), float(np.max(x))
        sources[lo] = sources[hi] = (f"data: range of the {what}" if data.has(q) else
                                     f"data: no {q} channel, {what} 0")
    if data.has("vx"):
        vals["LONGVL"] = float(np.median(data.vx))
        sources["LONGVL"] = "data: median speed"
    else:
        kept.append(f"LONGVL {start['LONGVL']:g} m/s (no vx column)")
        sources["LONGVL"] = "start file (no vx column)"
    r_data = _unloaded_radius(data)
    if radius is not None:
        vals["UNLOADED_RADIUS"], sources["UNLOADED_RADIUS"] = radius, "--radius"
    elif r_data is not None:
        vals["UNLOADED_RADIUS"] = r_data
        sources["UNLOADED_RADIUS"] = "data: loaded radius rl extrapolated to Fz = 0"
    else:
        kept.append(f"UNLOADED_RADIUS {start.r0:g} m (--radius)")
        sources["UNLOADED_RADIUS"] = "start file (no --radius, no loaded-radius channel)"
    for key, opt, value in (("WIDTH", "--width", width), ("RIM_RADIUS", "--rim-radius",
                                                          rim_radius)):
        if value is not None:
            vals[key], sources[key] = value, opt
        elif key in start.extra:
            kept.append(f"{key} {start.extra[key]:g} m ({opt})")
            sources[key] = f"start file (no {opt})"
        else:
            kept.append(f"{key} not set ({opt})")
    r0 = vals.get("UNLOADED_RADIUS", start.r0)
    if rim_radius is not None and rim_radius >= r0:
        raise ConfigError(f"--rim-radius: expected below the unloaded radius {r0:g} m, got "
                          f"{rim_radius!r}")
    if kept:
        warn.insert(0, f"not in the data and no option given, kept from the start file "
                       f"{start.name}: {'; '.join(kept)}")
    base = renormalised(start, vals["FNOMIN"], vals.get("LONGVL", start["LONGVL"]))
    if mf6 and "NOMPRES" in vals and vals["NOMPRES"] != start["NOMPRES"]:
        base = repressurised(base, vals["NOMPRES"])
        n_p = level_index(data.pressure, PRESSURE_LEVEL_TOL)[1].size if data.has("pressure") else 1
        warn.append(
            f"NOMPRES {vals['NOMPRES'] / 1e3:g} kPa, the start file's {start['NOMPRES'] / 1e3:g} "
            "kPa: its pressure coefficients (PPX1-4, PPY1-5, PFZ1, PCFX3, PCFY3, QSY1-6 by "
            "QSY8) converted to the new NOMPRES, the start file's forces at every pressure "
            "unchanged; " + ("not fitted (one pressure level)" if n_p < 2 else
                             "the fit's start values")
        )
    return TestedTire(base.with_coefficients(**vals), data, sources, warn)
