"""The Magic Formula tire as a coefficient model: validated SI coefficients, the packed array the
numba kernel reads, scaling, and the forces and characteristics evaluated by the kernel.

The equations exist once, in :mod:`wheelslip.tire.kernel` (MF 5.2 and MF 6.1/6.2 branches; list
and sources in its docstring); the methods here broadcast numpy arrays and run one of the
kernel's compiled loops over the points (``combined_forces_array``, ``point_loop``). The
independent check is the hand-written scalar formulation of the published equations in the tests
(``tests/tire/test_tire_equations.py``, ``test_mf61.py``). Reading and writing ``.tir`` files is
:mod:`wheelslip.tire.tir_io`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Self

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ConfigError, TireFileError
from . import coefficients as C
from . import kernel as K
from .tir import SI_UNITS, TirFile

#: FITTYP values of MF 5.2 (6 = MF-Tyre 5.x, 21 = PAC2002).
SUPPORTED_FITTYP = C.FITTYP_MF52
#: FITTYP values of MF 6.1/6.2 (:class:`wheelslip.tire.MagicFormula61`).
MF6_FITTYP = C.FITTYP_MF6
_VERSION = {6: "5.2", 21: "5.2", 61: "6.1", 62: "6.2"}


def _flat(*args: ArrayLike) -> tuple[tuple[int, ...], list[np.ndarray]]:
    """The broadcast shape of ``args`` and each, broadcast, as a C-contiguous 1-D float64 array
    (what the kernel's compiled loops take)."""
    arrs = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in args))
    return arrs[0].shape, [np.ascontiguousarray(a).ravel() for a in arrs]


@dataclass(frozen=True)
class TireForces:
    """Tire forces (N) and rolling-resistance moment (N m), ISO-W signs, numpy arrays."""

    fx: np.ndarray
    fy: np.ndarray
    my: np.ndarray


class MagicFormula52:
    """Immutable MF 5.2 tire: coefficients in SI, packed array for the kernel, evaluation.

    Construction, scaling and evaluation are shared with :class:`wheelslip.tire.MagicFormula61`
    (a subclass, so every consumer of a tire takes either); :attr:`version` tells them apart.
    Read a file with :func:`wheelslip.tire.load`, write one with :func:`wheelslip.tire.save`.

    Parameters
    ----------
    coefficients : mapping
        ``.tir`` key -> value (SI). Must contain every required key of the version
        (``coefficients.required_for``); missing secondary coefficients take the MF-Tyre
        defaults (``coefficients.DEFAULTS``) with one warning. Keys not used by the model are
        kept (``extra``) and written back by :func:`wheelslip.tire.save`.
    name : str
        Label (file name).
    """

    __slots__ = ("_coef", "_extra", "_layout", "_packed", "name", "fittyp")
    _coef: Mapping[str, float]  #: the model's coefficients (SI), read-only
    _extra: Mapping[str, Any]  #: file entries the model does not use, kept for writing
    _layout: TirFile | None  #: the file it was read from (sections, order), for writing
    _packed: np.ndarray  #: the coefficients as the kernel's array
    name: str
    fittyp: int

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

    def with_scaling(self, **factors: float) -> Self:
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
                    f"tire scaling: unknown MF {self.version} scaling factor {key!r}, expected "
                    f"one of {', '.join(allowed)}"
                )
            try:
                v = float(val)
            except (TypeError, ValueError):
                raise ConfigError(f"tire scaling {k}: expected a number, got {val!r}") from None
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigError(f"tire scaling {k}: expected a finite number >= 0, got {val!r}")
            new[k] = v
        new.update(self._extra)
        return type(self)(new, name=self.name, _layout=self._layout, _warn=False)

    def with_coefficients(self, **values: float) -> Self:
        """A new tire with any coefficients replaced (no warning for defaults)."""
        new = dict(self._coef)
        new.update(self._extra)
        new.update({k.upper(): v for k, v in values.items()})
        return type(self)(new, name=self.name, _layout=self._layout, _warn=False)

    def on_road(self, mu: float) -> Self:
        """The tire on a road of friction ``mu`` (-, >= 0): LMUX and LMUY multiplied by ``mu``
        (:func:`wheelslip.tire.kernel.apply_road_friction`, the rule the vehicle uses)."""
        if not (math.isfinite(mu) and mu >= 0.0):
            raise ConfigError(f"road friction: expected a finite mu >= 0, got {mu!r}")
        p = self._packed.copy()
        K.apply_road_friction_entry(p, self._packed, float(mu))
        return self.with_coefficients(LMUX=p[C.LMUX], LMUY=p[C.LMUY])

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

    # ---- model: the kernel (MF 5.2 or MF 6.x branch by FITTYP) --------------------------------
    def forces(
        self,
        fz: ArrayLike,
        kappa: ArrayLike,
        alpha: ArrayLike,
        gamma: ArrayLike = 0.0,
        vx: ArrayLike = 20.0,
    ) -> TireForces:
        """Combined-slip forces and rolling-resistance moment, inputs broadcast together (the
        kernel's array loop).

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
        shape, (fz, kappa, alpha, gamma, vx) = _flat(fz, kappa, alpha, gamma, vx)
        fx, fy = self._combined(fz, kappa, alpha, gamma, vx)
        (my,) = K.point_loop("rolling_resistance_moment", self._packed, fz, fx, vx, gamma)
        return TireForces(fx=fx.reshape(shape), fy=fy.reshape(shape), my=my.reshape(shape))

    def _combined(self, fz: np.ndarray, kappa: np.ndarray, alpha: np.ndarray, gamma: np.ndarray,
                  vx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Combined Fx, Fy (N) of equal-length 1-D arrays (the kernel's compiled array loop)."""
        fx = np.empty(fz.shape)
        fy = np.empty(fz.shape)
        K.combined_forces_array(self._packed, fz, kappa, alpha, gamma, vx, fx, fy)
        return fx, fy

    def fx_pure(
        self, fz: ArrayLike, kappa: ArrayLike, gamma: ArrayLike = 0.0, vx: ArrayLike = 20.0
    ) -> np.ndarray:
        """Pure longitudinal force Fx0 (N) = combined Fx at alpha = 0 (Gxa = 1 exactly)."""
        shape, (fz, kappa, alpha, gamma, vx) = _flat(fz, kappa, 0.0, gamma, vx)
        return self._combined(fz, kappa, alpha, gamma, vx)[0].reshape(shape)

    def fy_pure(
        self, fz: ArrayLike, alpha: ArrayLike, gamma: ArrayLike = 0.0, vx: ArrayLike = 20.0
    ) -> np.ndarray:
        """Pure lateral force Fy0 (N) = combined Fy at kappa = 0 (Gyk = 1, SVyk = 0 exactly)."""
        shape, (fz, kappa, alpha, gamma, vx) = _flat(fz, 0.0, alpha, gamma, vx)
        return self._combined(fz, kappa, alpha, gamma, vx)[1].reshape(shape)

    def _points(self, name: str, *args: ArrayLike) -> tuple[np.ndarray, ...]:
        """The kernel's per-point function ``name`` (``kernel.POINT_FUNCTIONS``) over the
        broadcast ``args``, one compiled loop; arrays of the broadcast shape."""
        shape, flat = _flat(*args)
        return tuple(o.reshape(shape) for o in K.point_loop(name, self._packed, *flat))

    def peak_friction(self, fz: ArrayLike, gamma: ArrayLike = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Peak friction factors (mux, muy) = Dx/Fz, Dy/Fz (-), scaling and pressure included."""
        mux, muy = self._points("peak_friction", fz, gamma)
        return mux, muy

    def slip_stiffness(self, fz: ArrayLike) -> np.ndarray:
        """Longitudinal slip stiffness Kx (N per unit slip)."""
        return self._points("slip_stiffnesses", fz, 0.0)[0]

    def cornering_stiffness(self, fz: ArrayLike, gamma: ArrayLike = 0.0) -> np.ndarray:
        """Cornering stiffness Ky = dFy0/dalpha at alpha* = -SHy (N/rad)."""
        return self._points("slip_stiffnesses", fz, gamma)[1]

    def rolling_resistance_moment(
        self, fz: ArrayLike, fx: ArrayLike, vx: ArrayLike, gamma: ArrayLike = 0.0
    ) -> np.ndarray:
        """Rolling-resistance moment My (N m), see ``kernel.rolling_resistance_moment``."""
        return self._points("rolling_resistance_moment", fz, fx, vx, gamma)[0]

    def relaxation_lengths(
        self, fz: ArrayLike, gamma: ArrayLike = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Relaxation lengths (sigma_kappa, sigma_alpha) = (Kx/Cx, |Ky|/Cy) in m."""
        sk, sa = self._points("relaxation_lengths", fz, gamma)
        return sk, sa

    def effective_rolling_radius(self, fz: ArrayLike, omega: ArrayLike) -> np.ndarray:
        """Effective rolling radius Re (m), see ``kernel.effective_rolling_radius``."""
        return self._points("effective_rolling_radius", fz, omega)[0]
