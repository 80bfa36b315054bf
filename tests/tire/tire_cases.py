"""Helpers of the tire tests: a hand-made coefficient set with every term non-zero."""

from __future__ import annotations

from wheelslip.tire import MagicFormula52
from wheelslip.tire import coefficients as C

#: A coefficient set where every MF 5.2 Fx/Fy term is active (values are arbitrary but realistic).
RICH = {
    "FNOMIN": 4000.0, "UNLOADED_RADIUS": 0.30, "LONGVL": 16.0, "VXLOW": 1.0, "KVLOW0": 2000.0,
    "VERTICAL_STIFFNESS": 250000.0, "Q_FZ1": 0.0, "BREFF": 8.0, "DREFF": 0.25, "FREFF": 0.07,
    "Q_RE0": 1.01, "Q_V1": 0.001,
    "PCX1": 1.6, "PDX1": 1.2, "PDX2": -0.1, "PDX3": 2.0, "PEX1": 0.2, "PEX2": 0.1, "PEX3": -0.05,
    "PEX4": 0.3, "PKX1": 20.0, "PKX2": 1.0, "PKX3": 0.3, "PHX1": 0.002, "PHX2": -0.001,
    "PVX1": 0.01, "PVX2": 0.005, "RBX1": 12.0, "RBX2": 8.0, "RCX1": 1.1, "REX1": -0.3,
    "REX2": 0.1, "RHX1": 0.01, "PTX1": 0.6, "PTX2": 0.1, "PTX3": 0.2,
    "PCY1": 1.3, "PDY1": 1.1, "PDY2": -0.15, "PDY3": 1.5, "PEY1": -0.5, "PEY2": 0.1,
    "PEY3": 0.1, "PEY4": 0.5, "PKY1": -18.0, "PKY2": 1.8, "PKY3": 0.5, "PHY1": 0.003,
    "PHY2": 0.001, "PHY3": 0.05, "PVY1": 0.02, "PVY2": 0.01, "PVY3": 0.2, "PVY4": -0.1,
    "RBY1": 9.0, "RBY2": 6.0, "RBY3": 0.01, "RCY1": 1.05, "REY1": -0.2, "REY2": 0.1,
    "RHY1": 0.005, "RHY2": 0.002, "RVY1": 0.05, "RVY2": 0.01, "RVY3": -0.2, "RVY4": 10.0,
    "RVY5": 1.9, "RVY6": 10.0, "PTY1": 1.5, "PTY2": 2.5,
    "QSY1": 0.012, "QSY2": 0.02, "QSY3": 0.001, "QSY4": 0.0005,
}
RICH_SCALING = {
    "LFZO": 1.05, "LCX": 1.02, "LMUX": 0.8, "LEX": 0.9, "LKX": 1.1, "LHX": 1.2, "LVX": 0.7,
    "LGAX": 1.3, "LCY": 0.98, "LMUY": 0.85, "LEY": 1.1, "LKY": 0.9, "LHY": 0.8, "LVY": 1.2,
    "LGAY": 0.9, "LXAL": 1.1, "LYKA": 0.9, "LVYKA": 1.2, "LSGKP": 1.1, "LSGAL": 0.9, "LMY": 1.3,
}


def make_tire(**overrides: float) -> MagicFormula52:
    """A tire with the RICH coefficients, unit scaling unless overridden."""
    coef = {**{k: 1.0 for k in C.SCALING_FACTORS}, **RICH, **overrides}
    return MagicFormula52(coef, name="rich", _warn=False)


def symmetric_tire(**overrides: float) -> MagicFormula52:
    """RICH with every shift and asymmetry removed."""
    zero = {k: 0.0 for k in ("PHX1", "PHX2", "PVX1", "PVX2", "PEX4", "RHX1", "PHY1", "PHY2",
                             "PHY3", "PVY1", "PVY2", "PVY3", "PVY4", "PEY3", "PEY4", "RBY3",
                             "RHY1", "RHY2", "RVY1", "RVY2", "RVY3")}
    return make_tire(**{**zero, **overrides})
