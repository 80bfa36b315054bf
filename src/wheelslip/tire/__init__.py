"""Magic Formula tire models (MF 5.2 and MF 6.1/6.2): .tir files, vectorised forces, numba kernel,
optimal slip.

>>> from wheelslip.tire import load, load_default
>>> tire = load_default().with_scaling(LMUX=0.6, LMUY=0.6)
>>> f = tire.forces(3000.0, [0.0, 0.05], 0.0)
"""

from __future__ import annotations

from importlib import resources

from .magic_formula import MagicFormula52, TireForces
from .mf61 import MagicFormula61
from .optimal import OptimalSlip, optimal_slip
from .tir_io import load, save

__all__ = [
    "MagicFormula52",
    "MagicFormula61",
    "OptimalSlip",
    "TireForces",
    "default_tire_path",
    "load",
    "load_default",
    "optimal_slip",
    "save",
]


def default_tire_path() -> str:
    """Path of the packaged default tire ``wheelslip/data/default_tire.tir``."""
    return str(resources.files("wheelslip").joinpath("data/default_tire.tir"))


def load_default() -> MagicFormula52:
    """The project's default race slick (see docs/tire.md for its calibration)."""
    return load(default_tire_path())
