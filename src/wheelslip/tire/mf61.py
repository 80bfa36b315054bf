"""MF 6.1/6.2 tire (FITTYP 61/62): the same immutable tire as MF 5.2, evaluated by the kernel.

The MF 6.x equations exist once, in the MF 6 branch of :mod:`wheelslip.tire.kernel` (their list
and sources are in its docstring and in ``docs/tire.md``); the evaluation methods are those of
:class:`~wheelslip.tire.magic_formula.MagicFormula52`, the kernel choosing the branch by FITTYP.
Its independent oracle is the hand-written scalar formulation of the tests
(``tests/tire/test_mf61.py``).

MF 6.2 differs from MF 6.1 in the loaded-radius model (not used here); its force, rolling
resistance, relaxation-length and rolling-radius equations are those of MF 6.1.
"""

from __future__ import annotations

from .magic_formula import MF6_FITTYP, MagicFormula52


class MagicFormula61(MagicFormula52):
    """Immutable MF 6.1/6.2 tire (inflation pressure, MF 6 camber terms), kernel-evaluated.

    Everything is inherited from :class:`MagicFormula52` (construction, ``with_scaling``,
    ``with_coefficients``, ``packed``, the evaluation by the kernel's MF 6 branch). Required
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
