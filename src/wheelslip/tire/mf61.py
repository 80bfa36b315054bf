"""MF 6.1/6.2 tire (FITTYP 61/62): the same immutable tire as MF 5.2, evaluated by the kernel.

The MF 6.x equations exist once, in the MF 6 branch of :mod:`wheelslip.tire.kernel` (their list
and sources are in its docstring and in ``docs/tire.md``); this class evaluates them on numpy
arrays (broadcasting) through the kernel's array loop and scalar helpers. Its independent oracle
is the hand-written scalar formulation of the tests (``tests/tire/test_mf61.py``).

MF 6.2 differs from MF 6.1 in the loaded-radius model (not used here); its force, rolling
resistance, relaxation-length and rolling-radius equations are those of MF 6.1.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from . import kernel as K
from .magic_formula import MF6_FITTYP, MagicFormula52, TireForces

_rr = np.vectorize(K.rolling_resistance_moment, otypes=[float], excluded={0})
_relax = np.vectorize(K.relaxation_lengths, otypes=[float, float], excluded={0})
_stiff = np.vectorize(K.slip_stiffnesses, otypes=[float, float], excluded={0})
_peak = np.vectorize(K.peak_friction, otypes=[float, float], excluded={0})
_re = np.vectorize(K.effective_rolling_radius, otypes=[float], excluded={0})


class MagicFormula61(MagicFormula52):
    """Immutable MF 6.1/6.2 tire (inflation pressure, MF 6 camber terms), kernel-evaluated.

    Everything but the equations is inherited from :class:`MagicFormula52` (construction,
    ``from_tir``, ``with_scaling``, ``with_coefficients``, ``to_tir``, ``packed``). Required
    in addition to the MF 5.2 keys: NOMPRES (Pa) and the carcass stiffnesses
    LONGITUDINAL_STIFFNESS, LATERAL_STIFFNESS (N/m), which give the relaxation lengths; INFLPRES
    (operating pressure, Pa) defaults to NOMPRES. Change the pressure with
    :meth:`with_pressure`.
    """

    __slots__ = ()
    FITTYPS = MF6_FITTYP
    DEFAULT_FITTYP = 61

    def with_pressure(self, pressure: float) -> MagicFormula61:
        """A new tire at inflation pressure ``pressure`` (Pa, > 0)."""
        return self.with_coefficients(INFLPRES=float(pressure))

    @property
    def pressure(self) -> float:
        """Inflation pressure INFLPRES (Pa)."""
        return self._coef["INFLPRES"]

    # ---- model (the kernel's MF 6 branch) ---------------------------------------------------
    def forces(
        self,
        fz: ArrayLike,
        kappa: ArrayLike,
        alpha: ArrayLike,
        gamma: ArrayLike = 0.0,
        vx: ArrayLike = 20.0,
    ) -> TireForces:
        """Combined-slip forces (N) and rolling-resistance moment (N m), inputs broadcast
        together; arguments and signs as :meth:`MagicFormula52.forces`."""
        arrs = np.broadcast_arrays(
            *(np.asarray(a, dtype=np.float64) for a in (fz, kappa, alpha, gamma, vx))
        )
        shape = arrs[0].shape
        fz, kappa, alpha, gamma, vx = (np.ascontiguousarray(a).ravel() for a in arrs)
        fx = np.empty(fz.shape)
        fy = np.empty(fz.shape)
        K.combined_forces_array(self._packed, fz, kappa, alpha, gamma, vx, fx, fy)
        my = _rr(self._packed, fz, fx, vx, gamma) if fz.size else np.empty(0)
        return TireForces(fx=fx.reshape(shape), fy=fy.reshape(shape), my=my.reshape(shape))

    def fx_pure(
        self, fz: ArrayLike, kappa: ArrayLike, gamma: ArrayLike = 0.0, vx: ArrayLike = 20.0
    ) -> np.ndarray:
        """Pure longitudinal force Fx0 (N) = combined Fx at alpha = 0 (Gxa = 1 exactly)."""
        return self.forces(fz, kappa, 0.0, gamma, vx).fx

    def fy_pure(
        self, fz: ArrayLike, alpha: ArrayLike, gamma: ArrayLike = 0.0, vx: ArrayLike = 20.0
    ) -> np.ndarray:
        """Pure lateral force Fy0 (N) = combined Fy at kappa = 0 (Gyk = 1, SVyk = 0 exactly)."""
        return self.forces(fz, 0.0, alpha, gamma, vx).fy

    def peak_friction(self, fz: ArrayLike, gamma: ArrayLike = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Peak friction factors (mux, muy) = Dx/Fz, Dy/Fz (-), scaling and pressure included."""
        return _peak(self._packed, np.asarray(fz, float), np.asarray(gamma, float))

    def slip_stiffness(self, fz: ArrayLike) -> np.ndarray:
        """Longitudinal slip stiffness Kx (N per unit slip)."""
        return _stiff(self._packed, np.asarray(fz, float), 0.0)[0]

    def cornering_stiffness(self, fz: ArrayLike, gamma: ArrayLike = 0.0) -> np.ndarray:
        """Cornering stiffness Ky = dFy0/dalpha at alpha* = -SHy (N/rad)."""
        return _stiff(self._packed, np.asarray(fz, float), np.asarray(gamma, float))[1]

    def rolling_resistance_moment(
        self, fz: ArrayLike, fx: ArrayLike, vx: ArrayLike, gamma: ArrayLike = 0.0
    ) -> np.ndarray:
        """MF 6.x rolling-resistance moment My (N m), see ``kernel.rolling_resistance_moment``."""
        return _rr(self._packed, np.asarray(fz, float), fx, vx, gamma)

    def relaxation_lengths(
        self, fz: ArrayLike, gamma: ArrayLike = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Relaxation lengths (sigma_kappa, sigma_alpha) = (Kx/Cx, |Ky|/Cy) in m."""
        return _relax(self._packed, np.asarray(fz, float), np.asarray(gamma, float))

    def effective_rolling_radius(self, fz: ArrayLike, omega: ArrayLike) -> np.ndarray:
        """Effective rolling radius Re (m), see ``kernel.effective_rolling_radius``."""
        return _re(self._packed, np.asarray(fz, float), np.asarray(omega, float))
