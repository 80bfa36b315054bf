"""MF 5.2 (PAC2002) tire model, vectorised numpy reference implementation.

The equations are those of :mod:`wheelslip.tire.kernel` (see its module docstring for the full
list and sources); this module evaluates them on numpy arrays with broadcasting and is the reference
the numba kernel is tested against (equal to 1e-12 relative).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ConfigError, TireFileError
from . import coefficients as C
from .tir import SI_UNITS, TirEntry, TirFile, read_tir_file, write_tir_file

#: FITTYP values of MF 5.2 (6 = MF-Tyre 5.x, 21 = PAC2002).
SUPPORTED_FITTYP = C.FITTYP_MF52
#: FITTYP values of MF 6.1/6.2 (:class:`wheelslip.tire.MagicFormula61`).
MF6_FITTYP = C.FITTYP_MF6
_VERSION = {6: "5.2", 21: "5.2", 61: "6.1", 62: "6.2"}
EPS = 1e-6


@dataclass(frozen=True)
class TireForces:
    """Tire forces (N) and rolling-resistance moment (N m), ISO-W signs, numpy arrays."""

    fx: np.ndarray
    fy: np.ndarray
    my: np.ndarray


def _sgn(x: np.ndarray) -> np.ndarray:
    return np.where(x >= 0.0, 1.0, -1.0)


def _low_speed_weight(vx: np.ndarray, vxlow: float) -> np.ndarray:
    avx = np.abs(vx)
    if vxlow <= 0.0:
        return np.ones_like(avx)
    w = 1.0 - 0.5 * (1.0 + np.cos(np.pi * np.minimum(avx, vxlow) / vxlow))
    return np.where(avx >= vxlow, 1.0, w)


def _fmt_fit(fit: object) -> str:
    return str(int(fit)) if isinstance(fit, float) and fit.is_integer() else repr(fit)


def _class_for(fit: object) -> type[MagicFormula52] | None:
    """The class that evaluates FITTYP ``fit`` (a float read from a file), or None."""
    if not isinstance(fit, float):
        return None
    if fit in SUPPORTED_FITTYP:
        return MagicFormula52
    if fit in MF6_FITTYP:
        from .mf61 import MagicFormula61

        return MagicFormula61
    return None


class MagicFormula52:
    """Immutable MF 5.2 tire: coefficients in SI, evaluation in numpy, packed array for numba.

    Construction, file I/O and scaling are shared with :class:`wheelslip.tire.MagicFormula61`
    (a subclass, so every consumer of a tire takes either); :attr:`version` tells them apart.

    Parameters
    ----------
    coefficients : mapping
        ``.tir`` key -> value (SI). Must contain every required key of the version
        (``coefficients.required_for``); missing secondary coefficients take the MF-Tyre
        defaults (``coefficients.DEFAULTS``) with one warning. Keys not used by the model are
        kept (``extra``) and written back by :meth:`to_tir`.
    name : str
        Label (file name).
    """

    __slots__ = ("_coef", "_extra", "_layout", "_packed", "name", "fittyp")

    #: FITTYP values this class evaluates, and the one assumed when a file has none.
    FITTYPS: tuple[int, ...] = SUPPORTED_FITTYP
    DEFAULT_FITTYP: int = 6

    def __init__(
        self,
        coefficients: Mapping[str, Any],
        *,
        name: str = "",
        _layout: TirFile | None = None,
        _warn: bool = True,
    ) -> None:
        coef: dict[str, float] = {}
        extra: dict[str, Any] = {}
        for key, val in coefficients.items():
            k = key.upper()
            if k in C.DEFAULTS or k in C.REQUIRED:
                try:
                    coef[k] = float(val)
                except (TypeError, ValueError):
                    raise TireFileError(f"{name}: {k}: expected a number, got {val!r}") from None
                if not math.isfinite(coef[k]):
                    raise TireFileError(f"{name}: {k}: expected a finite number, got {val!r}")
            else:
                extra[k] = val
        lmuv = extra.get("LMUV", 0.0)
        if lmuv != 0.0:  # 4.E7: friction falling with slip speed, not modelled
            raise TireFileError(
                f"{name}: LMUV: expected 0 (friction decay with slip speed is not modelled), "
                f"got {lmuv!r}"
            )
        fittyp = coef.setdefault("FITTYP", float(self.DEFAULT_FITTYP))
        if fittyp not in self.FITTYPS:
            raise TireFileError(f"{name}: FITTYP: {self._fittyp_hint(fittyp)}")
        fit = int(fittyp)
        missing = [k for k in C.required_for(fit) if k not in coef]
        if missing:
            raise TireFileError(f"{name}: missing required coefficient {missing[0]}")
        own = C.names_for(fit)
        defaulted = [k for k in own if k not in coef]
        for k in C.NAMES:
            if k not in coef:
                coef[k] = C.DEFAULTS[k]
        if fit in MF6_FITTYP and "INFLPRES" in defaulted:
            coef["INFLPRES"] = coef["NOMPRES"]  # operating pressure = nominal
        if defaulted and _warn:
            warnings.warn(
                f"{name}: {len(defaulted)} MF {_VERSION[fit]} coefficients missing, using "
                "MF-Tyre defaults: " + ", ".join(f"{k}={coef[k]:g}" for k in defaulted),
                stacklevel=3,
            )
        positive = ["FNOMIN", "UNLOADED_RADIUS"]
        if fit in MF6_FITTYP:
            positive += ["NOMPRES", "INFLPRES", "LONGITUDINAL_STIFFNESS", "LATERAL_STIFFNESS"]
        for k in positive:
            if not coef[k] > 0.0:
                raise TireFileError(f"{name}: {k}: expected > 0, got {coef[k]!r}")
        object.__setattr__(self, "_coef", MappingProxyType(coef))
        object.__setattr__(self, "_extra", MappingProxyType(extra))
        object.__setattr__(self, "_layout", _layout)
        packed = np.array([coef[k] for k in C.NAMES], dtype=np.float64)
        packed.setflags(write=False)
        object.__setattr__(self, "_packed", packed)
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "fittyp", fit)

    @classmethod
    def _fittyp_hint(cls, fittyp: object) -> str:
        """Why ``fittyp`` is refused by this class, and what to use instead (one line)."""
        if isinstance(fittyp, float) and fittyp in MF6_FITTYP and cls.FITTYPS != MF6_FITTYP:
            return (
                f"{int(fittyp)} is MF {_VERSION[int(fittyp)]}, expected {cls._fittyp_list()} "
                "for this class: read the file with wheelslip.tire.load() (any version)"
            )
        if isinstance(fittyp, float) and fittyp in SUPPORTED_FITTYP and cls.FITTYPS != (
            SUPPORTED_FITTYP
        ):
            return (
                f"{int(fittyp)} is MF 5.2, expected {cls._fittyp_list()} for this class: read "
                "the file with wheelslip.tire.load() (any version)"
            )
        return (
            f"unsupported value {fittyp!r}, expected 6 or 21 (MF 5.2), 61 (MF 6.1) or 62 "
            "(MF 6.2)"
        )

    @classmethod
    def _fittyp_list(cls) -> str:
        return " or ".join(str(f) for f in cls.FITTYPS)

    @property
    def version(self) -> str:
        """Magic Formula version: ``"5.2"``, ``"6.1"`` or ``"6.2"``."""
        return _VERSION[self.fittyp]

    def __setattr__(self, key: str, value: Any) -> None:
        raise AttributeError(f"{type(self).__name__} is immutable (tried to set {key!r})")

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(name={self.name!r}, FNOMIN={self['FNOMIN']:g} N, "
            f"R0={self.r0:g} m)"
        )

    # ---- construction ---------------------------------------------------------------------
    @classmethod
    def from_tir(cls, path: str | Path) -> MagicFormula52:
        """Read a .tir file; values are converted to SI.

        ``MagicFormula52.from_tir`` reads every supported version and returns the matching class
        (a :class:`MagicFormula61` for FITTYP 61/62, a subclass); ``MagicFormula61.from_tir``
        reads MF 6.1/6.2 only. :func:`wheelslip.tire.load` is the same as the former.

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

    def with_scaling(self, **factors: float) -> MagicFormula52:
        """A new tire with the given scaling factors (e.g. ``LMUX=0.6``) replacing the current ones.

        Raises
        ------
        ConfigError
            Unknown scaling-factor name or a value that is not a finite number >= 0.
        """
        new = dict(self._coef)
        allowed = C.scaling_factors_for(self.fittyp)
        for key, val in factors.items():
            k = key.upper()
            if k not in allowed:
                raise ConfigError(
                    f"with_scaling: unknown MF {self.version} scaling factor {key!r}, expected "
                    f"one of {', '.join(allowed)}"
                )
            try:
                v = float(val)
            except (TypeError, ValueError):
                raise ConfigError(f"with_scaling: {k}: expected a number, got {val!r}") from None
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigError(f"with_scaling: {k}: expected a finite number >= 0, got {val!r}")
            new[k] = v
        new.update(self._extra)
        return type(self)(new, name=self.name, _layout=self._layout, _warn=False)

    def with_coefficients(self, **values: float) -> MagicFormula52:
        """A new tire with any coefficients replaced (no warning for defaults)."""
        new = dict(self._coef)
        new.update(self._extra)
        new.update({k.upper(): v for k, v in values.items()})
        return type(self)(new, name=self.name, _layout=self._layout, _warn=False)

    def to_tir(self, path: str | Path) -> None:
        """Write a .tir file (SI units, LF endings) that :meth:`from_tir` reads back equal."""
        own = C.names_for(self.fittyp)
        vals: dict[str, Any] = {**self._extra, **{k: self._coef[k] for k in own}}
        written: set[str] = set()
        sections: list[tuple[str, list[TirEntry]]] = []
        layout = self._layout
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
                    new_entries.append(
                        TirEntry(e.key, vals.get(e.key, e.value), e.comment, e.line, e.quoted)
                    )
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
            sec = C.SECTION.get(key, "WHEELSLIP_EXTRA")
            if sec not in names:
                sections.append((sec, []))
                names.append(sec)
            desc = next((s[4] for s in C.SPEC if s[1] == key), "")
            val = vals[key]
            sections[names.index(sec)][1].append(
                TirEntry(key, val, desc, quoted=isinstance(val, str))
            )
            written.add(key)
        write_tir_file(TirFile(path=str(path), sections=sections), path)

    # ---- accessors ------------------------------------------------------------------------
    def __getitem__(self, key: str) -> Any:
        k = key.upper()
        if k in self._coef:
            return self._coef[k]
        return self._extra[k]

    @property
    def coefficients(self) -> Mapping[str, float]:
        """The MF 5.2 coefficients used by the model (SI), read-only."""
        return self._coef

    @property
    def extra(self) -> Mapping[str, Any]:
        """Keys of the file the model does not use (kept and written back), read-only."""
        return self._extra

    @property
    def packed(self) -> np.ndarray:
        """Read-only float64 array of the coefficients in ``coefficients.NAMES`` order (kernel)."""
        return self._packed

    @property
    def r0(self) -> float:
        """Unloaded radius R0 (m)."""
        return self._coef["UNLOADED_RADIUS"]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MagicFormula52):
            return NotImplemented
        return (
            dict(self._coef) == dict(other._coef)
            and self.fittyp == other.fittyp
            and self._model_extra() == other._model_extra()
        )

    def _model_extra(self) -> dict[str, Any]:
        """Extra keys except the [UNITS] entries and FITTYP (compared as ``fittyp``)."""
        skip = {*SI_UNITS, "PRESSURE", "FITTYP"}
        return {k: v for k, v in self._extra.items() if k not in skip}

    def __hash__(self) -> int:
        return hash(self._packed.tobytes())

    # ---- model ------------------------------------------------------------------------------
    def _common(self, fz: np.ndarray) -> tuple[np.ndarray, float]:
        c = self._coef
        fz0 = c["FNOMIN"] * c["LFZO"]
        return (fz - fz0) / fz0, fz0

    def _fx0(self, fz, kappa, gamma_s, red):
        c = self._coef
        dfz, _ = self._common(fz)
        gx = gamma_s * c["LGAX"]
        shx = (c["PHX1"] + c["PHX2"] * dfz) * c["LHX"] * red
        kx = kappa + shx
        cx = c["PCX1"] * c["LCX"]
        mux = (c["PDX1"] + c["PDX2"] * dfz) * (1.0 - c["PDX3"] * gx * gx) * c["LMUX"]
        dx = mux * fz
        ex = (
            (c["PEX1"] + c["PEX2"] * dfz + c["PEX3"] * dfz * dfz)
            * (1.0 - c["PEX4"] * _sgn(kx))
            * c["LEX"]
        )
        ex = np.minimum(ex, 1.0)
        kxk = fz * (c["PKX1"] + c["PKX2"] * dfz) * np.exp(c["PKX3"] * dfz) * c["LKX"]
        bx = kxk / (cx * dx + EPS * _sgn(dx))
        svx = fz * (c["PVX1"] + c["PVX2"] * dfz) * c["LVX"] * c["LMUX"] * red
        bk = bx * kx
        return dx * np.sin(cx * np.arctan(bk - ex * (bk - np.arctan(bk)))) + svx

    def _fy0(self, fz, alpha_s, gamma_s, red):
        c = self._coef
        dfz, fz0 = self._common(fz)
        gy = gamma_s * c["LGAY"]
        shy = ((c["PHY1"] + c["PHY2"] * dfz) * c["LHY"] + c["PHY3"] * gy) * red
        ay = alpha_s + shy
        cy = c["PCY1"] * c["LCY"]
        muy = (c["PDY1"] + c["PDY2"] * dfz) * (1.0 - c["PDY3"] * gy * gy) * c["LMUY"]
        dy = muy * fz
        ey = (
            (c["PEY1"] + c["PEY2"] * dfz)
            * (1.0 - (c["PEY3"] + c["PEY4"] * gy) * _sgn(ay))
            * c["LEY"]
        )
        ey = np.minimum(ey, 1.0)
        xk = fz / (c["PKY2"] * fz0)
        kya = (
            c["PKY1"]
            * fz0
            * (2.0 * xk / (1.0 + xk * xk))
            * (1.0 - c["PKY3"] * np.abs(gy))
            * c["LKY"]
        )
        by = kya / (cy * dy + EPS * _sgn(dy))
        svy = (
            fz
            * ((c["PVY1"] + c["PVY2"] * dfz) * c["LVY"] + (c["PVY3"] + c["PVY4"] * dfz) * gy)
            * c["LMUY"]
            * red
        )
        ba = by * ay
        fy0 = dy * np.sin(cy * np.arctan(ba - ey * (ba - np.arctan(ba)))) + svy
        return fy0, muy

    def _gxa(self, fz, kappa, alpha_s):
        c = self._coef
        dfz, _ = self._common(fz)
        rbx2k = c["RBX2"] * kappa
        bxa = c["RBX1"] / np.sqrt(1.0 + rbx2k * rbx2k) * c["LXAL"]
        cxa = c["RCX1"]
        exa = np.minimum(c["REX1"] + c["REX2"] * dfz, 1.0)
        shxa = c["RHX1"]
        u = bxa * (alpha_s + shxa)
        g = np.cos(cxa * np.arctan(u - exa * (u - np.arctan(u))))
        if shxa != 0.0:
            u0 = bxa * shxa
            g = g / np.cos(cxa * np.arctan(u0 - exa * (u0 - np.arctan(u0))))
        return g

    def _gyk_svyk(self, fz, kappa, alpha_s, gamma_s, muy):
        c = self._coef
        dfz, _ = self._common(fz)
        gy = gamma_s * c["LGAY"]
        rby2a = c["RBY2"] * (alpha_s - c["RBY3"])
        byk = c["RBY1"] / np.sqrt(1.0 + rby2a * rby2a) * c["LYKA"]
        cyk = c["RCY1"]
        eyk = np.minimum(c["REY1"] + c["REY2"] * dfz, 1.0)
        shyk = c["RHY1"] + c["RHY2"] * dfz
        v = byk * (kappa + shyk)
        g = np.cos(cyk * np.arctan(v - eyk * (v - np.arctan(v))))
        v0 = byk * shyk
        g0 = np.cos(cyk * np.arctan(v0 - eyk * (v0 - np.arctan(v0))))
        g = np.where(shyk != 0.0, g / np.where(shyk != 0.0, g0, 1.0), g)
        rvy4a = c["RVY4"] * alpha_s
        dvyk = (
            muy * fz * (c["RVY1"] + c["RVY2"] * dfz + c["RVY3"] * gy) / np.sqrt(1.0 + rvy4a * rvy4a)
        )
        if c["RVY5"] != 0.0:
            svyk = dvyk * np.sin(c["RVY5"] * np.arctan(c["RVY6"] * kappa)) * c["LVYKA"]
        else:
            svyk = np.zeros_like(dvyk)
        return g, svyk

    def _prep(self, fz, *args):
        arrs = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (fz, *args)))
        fz = arrs[0]
        on = fz > 0.0
        fzs = np.where(on, fz, self._coef["FNOMIN"])  # safe load where fz <= 0 (masked out)
        return on, fzs, arrs[1:]

    def forces(
        self,
        fz: ArrayLike,
        kappa: ArrayLike,
        alpha: ArrayLike,
        gamma: ArrayLike = 0.0,
        vx: ArrayLike = 20.0,
    ) -> TireForces:
        """Combined-slip forces and rolling-resistance moment, inputs broadcast together.

        Parameters
        ----------
        fz : array_like
            Vertical load (N); ``fz <= 0`` gives zero force and moment.
        kappa : array_like
            ISO longitudinal slip ``(omega Re - vx)/|vx|`` (-).
        alpha, gamma : array_like
            Slip angle and camber (rad).
        vx : array_like
            Longitudinal speed (m/s): sign, low-speed shift reduction below VXLOW, My speed terms.

        Returns
        -------
        TireForces
            ``fx``, ``fy`` (N), ``my`` (N m), ISO-W signs, arrays of the broadcast shape.
        """
        on, fzs, (kappa, alpha, gamma, vx) = self._prep(fz, kappa, alpha, gamma, vx)
        alpha_s = np.tan(alpha) * _sgn(vx)
        gamma_s = np.sin(gamma)
        red = _low_speed_weight(vx, self._coef["VXLOW"])
        fx0 = self._fx0(fzs, kappa, gamma_s, red)
        fy0, muy = self._fy0(fzs, alpha_s, gamma_s, red)
        fx = self._gxa(fzs, kappa, alpha_s) * fx0
        gyk, svyk = self._gyk_svyk(fzs, kappa, alpha_s, gamma_s, muy)
        fy = gyk * fy0 + svyk
        fx = np.where(on, fx, 0.0)
        fy = np.where(on, fy, 0.0)
        my = self.rolling_resistance_moment(np.where(on, fzs, 0.0), fx, vx)
        return TireForces(fx=fx, fy=fy, my=my)

    def fx_pure(
        self, fz: ArrayLike, kappa: ArrayLike, gamma: ArrayLike = 0.0, vx: ArrayLike = 20.0
    ) -> np.ndarray:
        """Pure longitudinal force Fx0 (N) at alpha = 0."""
        on, fzs, (kappa, gamma, vx) = self._prep(fz, kappa, gamma, vx)
        red = _low_speed_weight(vx, self._coef["VXLOW"])
        return np.where(on, self._fx0(fzs, kappa, np.sin(gamma), red), 0.0)

    def fy_pure(
        self, fz: ArrayLike, alpha: ArrayLike, gamma: ArrayLike = 0.0, vx: ArrayLike = 20.0
    ) -> np.ndarray:
        """Pure lateral force Fy0 (N) at kappa = 0."""
        on, fzs, (alpha, gamma, vx) = self._prep(fz, alpha, gamma, vx)
        red = _low_speed_weight(vx, self._coef["VXLOW"])
        fy0, _ = self._fy0(fzs, np.tan(alpha) * _sgn(vx), np.sin(gamma), red)
        return np.where(on, fy0, 0.0)

    def peak_friction(self, fz: ArrayLike, gamma: ArrayLike = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Peak friction factors (mux, muy) = Dx/Fz, Dy/Fz (-), scaling included."""
        c = self._coef
        fz = np.asarray(fz, dtype=float)
        dfz, _ = self._common(fz)
        g = np.sin(np.asarray(gamma, dtype=float))
        mux = (c["PDX1"] + c["PDX2"] * dfz) * (1.0 - c["PDX3"] * (g * c["LGAX"]) ** 2) * c["LMUX"]
        muy = (c["PDY1"] + c["PDY2"] * dfz) * (1.0 - c["PDY3"] * (g * c["LGAY"]) ** 2) * c["LMUY"]
        return mux, muy

    def slip_stiffness(self, fz: ArrayLike) -> np.ndarray:
        """Longitudinal slip stiffness Kx = dFx0/dkappa at kappa = -SHx (N per unit slip)."""
        c = self._coef
        fz = np.asarray(fz, dtype=float)
        dfz, _ = self._common(fz)
        return fz * (c["PKX1"] + c["PKX2"] * dfz) * np.exp(c["PKX3"] * dfz) * c["LKX"]

    def cornering_stiffness(self, fz: ArrayLike, gamma: ArrayLike = 0.0) -> np.ndarray:
        """Cornering stiffness Ky = dFy0/dalpha (N/rad; negative for PKY1 < 0)."""
        c = self._coef
        fz = np.asarray(fz, dtype=float)
        _, fz0 = self._common(fz)
        gy = np.sin(np.asarray(gamma, dtype=float)) * c["LGAY"]
        xk = fz / (c["PKY2"] * fz0)
        return (
            c["PKY1"]
            * fz0
            * (2.0 * xk / (1.0 + xk * xk))
            * (1.0 - c["PKY3"] * np.abs(gy))
            * c["LKY"]
        )

    def rolling_resistance_moment(self, fz: ArrayLike, fx: ArrayLike, vx: ArrayLike) -> np.ndarray:
        """MF 5.2 rolling-resistance moment My (N m), see ``kernel.rolling_resistance_moment``."""
        c = self._coef
        fz, fx, vx = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (fz, fx, vx)))
        v = vx / c["LONGVL"]
        my = (
            c["UNLOADED_RADIUS"]
            * fz
            * (c["QSY1"] + c["QSY2"] * fx / c["FNOMIN"] + c["QSY3"] * np.abs(v) + c["QSY4"] * v**4)
            * c["LMY"]
        )
        out = -_sgn(vx) * _low_speed_weight(vx, c["VXLOW"]) * my
        return np.where(fz > 0.0, out, 0.0)

    def relaxation_lengths(
        self, fz: ArrayLike, gamma: ArrayLike = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Relaxation lengths (sigma_kappa, sigma_alpha) in m, see ``kernel.relaxation_lengths``."""
        from .kernel import SIGMA_FZ_FLOOR

        c = self._coef
        fz0 = c["FNOMIN"]
        fz0p = fz0 * c["LFZO"]
        fze = np.maximum(np.asarray(fz, dtype=float), SIGMA_FZ_FLOOR * fz0p)
        dfz = (fze - fz0p) / fz0p
        r0 = c["UNLOADED_RADIUS"]
        sk = (
            fze * (c["PTX1"] + c["PTX2"] * dfz) * np.exp(-c["PTX3"] * dfz) * (r0 / fz0) * c["LSGKP"]
        )
        x = fze / (c["PTY2"] * fz0p)
        gy = np.sin(np.asarray(gamma, dtype=float)) * c["LGAY"]
        sa = (
            c["PTY1"]
            * (2.0 * x / (1.0 + x * x))
            * (1.0 - c["PKY3"] * np.abs(gy))
            * r0
            * c["LFZO"]
            * c["LSGAL"]
        )
        return sk, sa

    def effective_rolling_radius(self, fz: ArrayLike, omega: ArrayLike) -> np.ndarray:
        """Effective rolling radius Re (m), see ``kernel.effective_rolling_radius``."""
        from .kernel import vertical_stiffness

        c = self._coef
        fz, omega = np.broadcast_arrays(np.asarray(fz, float), np.asarray(omega, float))
        r0, fz0 = c["UNLOADED_RADIUS"], c["FNOMIN"]
        cz = vertical_stiffness(self._packed)
        fzp = np.maximum(fz, 0.0)
        w = omega * r0 / c["LONGVL"]
        r_om = r0 * (c["Q_RE0"] + c["Q_V1"] * w * w)
        if c["DREFF"] == 0.0 and c["FREFF"] == 0.0:
            return r_om - fzp / (3.0 * cz)
        return r_om - (fz0 / cz) * (
            c["DREFF"] * np.arctan(c["BREFF"] * fzp / fz0) + c["FREFF"] * fzp / fz0
        )
