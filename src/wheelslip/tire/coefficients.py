"""Magic Formula coefficient table: the fixed order of the packed float64 array the kernel reads.

One array layout serves MF 5.2 and MF 6.1/6.2: the MF 5.2 keys first (indices unchanged), then
FITTYP (the version the kernel branches on) and the keys MF 6.x added. A tire fills the keys of
the other version with neutral defaults (never written to its file), see :func:`names_for`.

``NAMES[i]`` is the .tir key stored at index ``i`` of :attr:`MagicFormula52.packed`; the module-
level integer constants (``PCX1 = ...``) are those indices, read by :mod:`wheelslip.tire.kernel` as
compile-time constants. ``SPEC`` gives, per key, the .tir section it is written to, its MF-Tyre
default (``None`` = required), the physical dimension used for ``[UNITS]`` conversion and a short
description. This file is generated-by-hand-once; ``tests/tire/test_coefficients.py`` checks that
every constant equals ``NAMES.index(name)``.
"""

from __future__ import annotations

#: (section, key, default or None if required, dimension, description)
SPEC: tuple[tuple[str, str, float | None, str, str], ...] = (
    ("MODEL", "LONGVL", 16.7, "speed", "Nominal (measurement) speed V0 (m/s)"),
    ("MODEL", "VXLOW", 1.0, "speed", "Low-speed limit of the slip calculation (m/s)"),
    (
        "MODEL",
        "KVLOW0",
        3000.0,
        "damping",
        "wheelslip extension: peak low-speed slip damping k_Vlow0 (N s/m)",
    ),
    ("DIMENSION", "UNLOADED_RADIUS", None, "length", "Free tyre radius R0 (m)"),
    ("VERTICAL", "FNOMIN", None, "force", "Nominal wheel load Fz0 (N)"),
    (
        "VERTICAL",
        "VERTICAL_STIFFNESS",
        0.0,
        "stiffness",
        "Vertical stiffness Cz (N/m), 0 = unknown",
    ),
    (
        "VERTICAL",
        "Q_FZ1",
        0.0,
        "none",
        "Vertical stiffness Cz = Q_FZ1 Fz0 / R0 if VERTICAL_STIFFNESS is 0",
    ),
    ("VERTICAL", "BREFF", 0.0, "none", "Low load stiffness of effective rolling radius"),
    ("VERTICAL", "DREFF", 0.0, "none", "Peak value of effective rolling radius"),
    ("VERTICAL", "FREFF", 0.0, "none", "High load stiffness of effective rolling radius"),
    ("VERTICAL", "Q_RE0", 1.0, "none", "Ratio of free tyre radius to nominal radius"),
    ("VERTICAL", "Q_V1", 0.0, "none", "Tyre radius increase with speed"),
    ("SCALING_COEFFICIENTS", "LFZO", 1.0, "none", "Scale factor of nominal load"),
    ("SCALING_COEFFICIENTS", "LCX", 1.0, "none", "Scale factor of Fx shape factor"),
    ("SCALING_COEFFICIENTS", "LMUX", 1.0, "none", "Scale factor of Fx peak friction"),
    ("SCALING_COEFFICIENTS", "LEX", 1.0, "none", "Scale factor of Fx curvature"),
    ("SCALING_COEFFICIENTS", "LKX", 1.0, "none", "Scale factor of Fx slip stiffness"),
    ("SCALING_COEFFICIENTS", "LHX", 1.0, "none", "Scale factor of Fx horizontal shift"),
    ("SCALING_COEFFICIENTS", "LVX", 1.0, "none", "Scale factor of Fx vertical shift"),
    ("SCALING_COEFFICIENTS", "LGAX", 1.0, "none", "Scale factor of camber for Fx"),
    ("SCALING_COEFFICIENTS", "LCY", 1.0, "none", "Scale factor of Fy shape factor"),
    ("SCALING_COEFFICIENTS", "LMUY", 1.0, "none", "Scale factor of Fy peak friction"),
    ("SCALING_COEFFICIENTS", "LEY", 1.0, "none", "Scale factor of Fy curvature"),
    ("SCALING_COEFFICIENTS", "LKY", 1.0, "none", "Scale factor of Fy cornering stiffness"),
    ("SCALING_COEFFICIENTS", "LHY", 1.0, "none", "Scale factor of Fy horizontal shift"),
    ("SCALING_COEFFICIENTS", "LVY", 1.0, "none", "Scale factor of Fy vertical shift"),
    ("SCALING_COEFFICIENTS", "LGAY", 1.0, "none", "Scale factor of camber for Fy"),
    ("SCALING_COEFFICIENTS", "LTR", 1.0, "none", "Scale factor of pneumatic trail (Mz)"),
    ("SCALING_COEFFICIENTS", "LRES", 1.0, "none", "Scale factor of residual torque (Mz)"),
    ("SCALING_COEFFICIENTS", "LGAZ", 1.0, "none", "Scale factor of camber for Mz"),
    ("SCALING_COEFFICIENTS", "LXAL", 1.0, "none", "Scale factor of alpha influence on Fx"),
    ("SCALING_COEFFICIENTS", "LYKA", 1.0, "none", "Scale factor of kappa influence on Fy"),
    ("SCALING_COEFFICIENTS", "LVYKA", 1.0, "none", "Scale factor of kappa induced Fy"),
    ("SCALING_COEFFICIENTS", "LS", 1.0, "none", "Scale factor of moment arm of Fx (Mz)"),
    ("SCALING_COEFFICIENTS", "LSGKP", 1.0, "none", "Scale factor of relaxation length of Fx"),
    ("SCALING_COEFFICIENTS", "LSGAL", 1.0, "none", "Scale factor of relaxation length of Fy"),
    ("SCALING_COEFFICIENTS", "LGYR", 1.0, "none", "Scale factor of gyroscopic torque"),
    ("SCALING_COEFFICIENTS", "LMX", 1.0, "none", "Scale factor of overturning couple"),
    ("SCALING_COEFFICIENTS", "LVMX", 1.0, "none", "Scale factor of Mx vertical shift"),
    ("SCALING_COEFFICIENTS", "LMY", 1.0, "none", "Scale factor of rolling resistance torque"),
    ("LONGITUDINAL_COEFFICIENTS", "PCX1", None, "none", "Shape factor Cfx"),
    ("LONGITUDINAL_COEFFICIENTS", "PDX1", None, "none", "Longitudinal friction Mux at Fznom"),
    ("LONGITUDINAL_COEFFICIENTS", "PDX2", 0.0, "none", "Variation of Mux with load"),
    ("LONGITUDINAL_COEFFICIENTS", "PDX3", 0.0, "none", "Variation of Mux with camber squared"),
    ("LONGITUDINAL_COEFFICIENTS", "PEX1", 0.0, "none", "Curvature Efx at Fznom"),
    ("LONGITUDINAL_COEFFICIENTS", "PEX2", 0.0, "none", "Variation of Efx with load"),
    ("LONGITUDINAL_COEFFICIENTS", "PEX3", 0.0, "none", "Variation of Efx with load squared"),
    ("LONGITUDINAL_COEFFICIENTS", "PEX4", 0.0, "none", "Factor in Efx while driving"),
    ("LONGITUDINAL_COEFFICIENTS", "PKX1", None, "none", "Slip stiffness Kfx/Fz at Fznom"),
    ("LONGITUDINAL_COEFFICIENTS", "PKX2", 0.0, "none", "Variation of Kfx/Fz with load"),
    ("LONGITUDINAL_COEFFICIENTS", "PKX3", 0.0, "none", "Exponent in Kfx/Fz with load"),
    ("LONGITUDINAL_COEFFICIENTS", "PHX1", 0.0, "none", "Horizontal shift Shx at Fznom"),
    ("LONGITUDINAL_COEFFICIENTS", "PHX2", 0.0, "none", "Variation of Shx with load"),
    ("LONGITUDINAL_COEFFICIENTS", "PVX1", 0.0, "none", "Vertical shift Svx/Fz at Fznom"),
    ("LONGITUDINAL_COEFFICIENTS", "PVX2", 0.0, "none", "Variation of Svx/Fz with load"),
    ("LONGITUDINAL_COEFFICIENTS", "RBX1", 0.0, "none", "Slope factor for combined Fx reduction"),
    (
        "LONGITUDINAL_COEFFICIENTS",
        "RBX2",
        0.0,
        "none",
        "Variation of slope Fx reduction with kappa",
    ),
    ("LONGITUDINAL_COEFFICIENTS", "RCX1", 0.0, "none", "Shape factor for combined Fx reduction"),
    ("LONGITUDINAL_COEFFICIENTS", "REX1", 0.0, "none", "Curvature factor of combined Fx"),
    ("LONGITUDINAL_COEFFICIENTS", "REX2", 0.0, "none", "Curvature factor of combined Fx with load"),
    ("LONGITUDINAL_COEFFICIENTS", "RHX1", 0.0, "none", "Shift factor for combined Fx reduction"),
    ("LONGITUDINAL_COEFFICIENTS", "PTX1", 0.0, "none", "Relaxation length SigKap0/Fz at Fznom"),
    ("LONGITUDINAL_COEFFICIENTS", "PTX2", 0.0, "none", "Variation of SigKap0/Fz with load"),
    (
        "LONGITUDINAL_COEFFICIENTS",
        "PTX3",
        0.0,
        "none",
        "Variation of SigKap0/Fz with exponent of load",
    ),
    ("LATERAL_COEFFICIENTS", "PCY1", None, "none", "Shape factor Cfy"),
    ("LATERAL_COEFFICIENTS", "PDY1", None, "none", "Lateral friction Muy"),
    ("LATERAL_COEFFICIENTS", "PDY2", 0.0, "none", "Variation of Muy with load"),
    ("LATERAL_COEFFICIENTS", "PDY3", 0.0, "none", "Variation of Muy with camber squared"),
    ("LATERAL_COEFFICIENTS", "PEY1", 0.0, "none", "Curvature Efy at Fznom"),
    ("LATERAL_COEFFICIENTS", "PEY2", 0.0, "none", "Variation of Efy with load"),
    ("LATERAL_COEFFICIENTS", "PEY3", 0.0, "none", "Zero order camber dependency of Efy"),
    ("LATERAL_COEFFICIENTS", "PEY4", 0.0, "none", "Variation of Efy with camber"),
    ("LATERAL_COEFFICIENTS", "PKY1", None, "none", "Maximum of stiffness Kfy/Fznom"),
    ("LATERAL_COEFFICIENTS", "PKY2", 2.0, "none", "Load at which Kfy reaches maximum (x Fznom)"),
    ("LATERAL_COEFFICIENTS", "PKY3", 0.0, "none", "Variation of Kfy/Fznom with camber"),
    ("LATERAL_COEFFICIENTS", "PHY1", 0.0, "none", "Horizontal shift Shy at Fznom"),
    ("LATERAL_COEFFICIENTS", "PHY2", 0.0, "none", "Variation of Shy with load"),
    ("LATERAL_COEFFICIENTS", "PHY3", 0.0, "none", "Variation of Shy with camber"),
    ("LATERAL_COEFFICIENTS", "PVY1", 0.0, "none", "Vertical shift Svy/Fz at Fznom"),
    ("LATERAL_COEFFICIENTS", "PVY2", 0.0, "none", "Variation of Svy/Fz with load"),
    ("LATERAL_COEFFICIENTS", "PVY3", 0.0, "none", "Variation of Svy/Fz with camber"),
    ("LATERAL_COEFFICIENTS", "PVY4", 0.0, "none", "Variation of Svy/Fz with camber and load"),
    ("LATERAL_COEFFICIENTS", "RBY1", 0.0, "none", "Slope factor for combined Fy reduction"),
    ("LATERAL_COEFFICIENTS", "RBY2", 0.0, "none", "Variation of slope Fy reduction with alpha"),
    ("LATERAL_COEFFICIENTS", "RBY3", 0.0, "none", "Shift term for alpha in slope Fy reduction"),
    ("LATERAL_COEFFICIENTS", "RCY1", 0.0, "none", "Shape factor for combined Fy reduction"),
    ("LATERAL_COEFFICIENTS", "REY1", 0.0, "none", "Curvature factor of combined Fy"),
    ("LATERAL_COEFFICIENTS", "REY2", 0.0, "none", "Curvature factor of combined Fy with load"),
    ("LATERAL_COEFFICIENTS", "RHY1", 0.0, "none", "Shift factor for combined Fy reduction"),
    (
        "LATERAL_COEFFICIENTS",
        "RHY2",
        0.0,
        "none",
        "Shift factor for combined Fy reduction with load",
    ),
    ("LATERAL_COEFFICIENTS", "RVY1", 0.0, "none", "Kappa induced side force Svyk/Muy*Fz at Fznom"),
    ("LATERAL_COEFFICIENTS", "RVY2", 0.0, "none", "Variation of Svyk/Muy*Fz with load"),
    ("LATERAL_COEFFICIENTS", "RVY3", 0.0, "none", "Variation of Svyk/Muy*Fz with camber"),
    ("LATERAL_COEFFICIENTS", "RVY4", 0.0, "none", "Variation of Svyk/Muy*Fz with alpha"),
    ("LATERAL_COEFFICIENTS", "RVY5", 0.0, "none", "Variation of Svyk/Muy*Fz with kappa"),
    ("LATERAL_COEFFICIENTS", "RVY6", 0.0, "none", "Variation of Svyk/Muy*Fz with atan(kappa)"),
    ("LATERAL_COEFFICIENTS", "PTY1", 0.0, "none", "Peak value of relaxation length SigAlp0/R0"),
    ("LATERAL_COEFFICIENTS", "PTY2", 0.0, "none", "Value of Fz/Fznom where SigAlp0 is extreme"),
    ("ROLLING_COEFFICIENTS", "QSY1", 0.0, "none", "Rolling resistance torque coefficient"),
    ("ROLLING_COEFFICIENTS", "QSY2", 0.0, "none", "Rolling resistance torque depending on Fx"),
    ("ROLLING_COEFFICIENTS", "QSY3", 0.0, "none", "Rolling resistance torque depending on speed"),
    ("ROLLING_COEFFICIENTS", "QSY4", 0.0, "none", "Rolling resistance torque depending on speed^4"),
    # ---- MF version and MF 6.1/6.2 (Besselink, Schmeitz & Pacejka 2010; Pacejka 3rd ed. ch. 4)
    ("MODEL", "FITTYP", 6.0, "none", "Magic Formula version: 6/21 = MF 5.2, 61/62 = MF 6.1/6.2"),
    ("OPERATING_CONDITIONS", "INFLPRES", 0.0, "pressure", "Inflation pressure p (Pa), 0 = NOMPRES"),
    ("OPERATING_CONDITIONS", "NOMPRES", 0.0, "pressure", "Nominal inflation pressure p0 (Pa)"),
    ("VERTICAL", "PFZ1", 0.0, "none", "Pressure effect on vertical stiffness"),
    ("STRUCTURAL", "LONGITUDINAL_STIFFNESS", 0.0, "stiffness", "Longitudinal stiffness (N/m)"),
    ("STRUCTURAL", "LATERAL_STIFFNESS", 0.0, "stiffness", "Overall lateral stiffness (N/m)"),
    ("STRUCTURAL", "PCFX1", 0.0, "none", "Longitudinal stiffness: linear load dependency"),
    ("STRUCTURAL", "PCFX2", 0.0, "none", "Longitudinal stiffness: quadratic load dependency"),
    ("STRUCTURAL", "PCFX3", 0.0, "none", "Longitudinal stiffness: pressure dependency"),
    ("STRUCTURAL", "PCFY1", 0.0, "none", "Lateral stiffness: linear load dependency"),
    ("STRUCTURAL", "PCFY2", 0.0, "none", "Lateral stiffness: quadratic load dependency"),
    ("STRUCTURAL", "PCFY3", 0.0, "none", "Lateral stiffness: pressure dependency"),
    ("SCALING_COEFFICIENTS", "LKYC", 1.0, "none", "Scale factor of camber force stiffness"),
    ("LONGITUDINAL_COEFFICIENTS", "PPX1", 0.0, "none", "Pressure on slip stiffness Kx: linear"),
    ("LONGITUDINAL_COEFFICIENTS", "PPX2", 0.0, "none", "Pressure on slip stiffness Kx: quadratic"),
    ("LONGITUDINAL_COEFFICIENTS", "PPX3", 0.0, "none", "Pressure on peak friction mux: linear"),
    ("LONGITUDINAL_COEFFICIENTS", "PPX4", 0.0, "none", "Pressure on peak friction mux: quadratic"),
    ("LONGITUDINAL_COEFFICIENTS", "RBX3", 0.0, "none", "Camber on stiffness of combined Fx"),
    ("LATERAL_COEFFICIENTS", "PEY5", 0.0, "none", "Variation of curvature Efy with camber squared"),
    ("LATERAL_COEFFICIENTS", "PKY4", 2.0, "none", "Curvature of stiffness Kfy"),
    ("LATERAL_COEFFICIENTS", "PKY5", 0.0, "none", "Peak stiffness variation with camber squared"),
    ("LATERAL_COEFFICIENTS", "PKY6", 0.0, "none", "Fy camber stiffness factor"),
    ("LATERAL_COEFFICIENTS", "PKY7", 0.0, "none", "Load dependency of camber stiffness"),
    ("LATERAL_COEFFICIENTS", "PPY1", 0.0, "none", "Pressure on cornering stiffness"),
    ("LATERAL_COEFFICIENTS", "PPY2", 0.0, "none", "Pressure on the load of peak Kfy"),
    ("LATERAL_COEFFICIENTS", "PPY3", 0.0, "none", "Pressure on peak friction muy: linear"),
    ("LATERAL_COEFFICIENTS", "PPY4", 0.0, "none", "Pressure on peak friction muy: quadratic"),
    ("LATERAL_COEFFICIENTS", "PPY5", 0.0, "none", "Pressure on camber stiffness"),
    ("LATERAL_COEFFICIENTS", "RBY4", 0.0, "none", "Camber on stiffness of combined Fy"),
    ("ROLLING_COEFFICIENTS", "QSY5", 0.0, "none", "Rolling resistance torque: camber squared"),
    ("ROLLING_COEFFICIENTS", "QSY6", 0.0, "none", "Rolling resistance: load x camber squared"),
    ("ROLLING_COEFFICIENTS", "QSY7", 0.0, "none", "Rolling resistance torque: load exponent"),
    ("ROLLING_COEFFICIENTS", "QSY8", 0.0, "none", "Rolling resistance torque: pressure exponent"),
)

NAMES: tuple[str, ...] = tuple(s[1] for s in SPEC)
N_COEF: int = len(NAMES)
DEFAULTS: dict[str, float] = {s[1]: s[2] for s in SPEC if s[2] is not None}
REQUIRED: tuple[str, ...] = tuple(s[1] for s in SPEC if s[2] is None)
SECTION: dict[str, str] = {s[1]: s[0] for s in SPEC}
DIMENSION: dict[str, str] = {s[1]: s[3] for s in SPEC}
SCALING_FACTORS: tuple[str, ...] = tuple(s[1] for s in SPEC if s[0] == "SCALING_COEFFICIENTS")

# ---- which keys belong to which Magic Formula version ---------------------------------------
#: FITTYP values of MF 5.2 (6 = MF-Tyre 5.x, 21 = PAC2002) and of MF 6.1/6.2.
FITTYP_MF52: tuple[int, ...] = (6, 21)
FITTYP_MF6: tuple[int, ...] = (61, 62)
#: Keys of MF 5.2 that MF 6.1/6.2 dropped (camber scalings, PHY3, the PTX/PTY relaxation
#: lengths: MF 6.x derives them from the carcass stiffnesses instead).
MF52_ONLY: frozenset[str] = frozenset(
    ("LGAX", "LGAY", "LGAZ", "LGYR", "LSGKP", "LSGAL", "PHY3", "PTX1", "PTX2", "PTX3", "PTY1",
     "PTY2")
)
#: Keys MF 6.1/6.2 added (everything after QSY4 in SPEC except FITTYP).
MF6_ONLY: frozenset[str] = frozenset(NAMES[NAMES.index("FITTYP") + 1 :])
#: Required in addition for MF 6.x: the pressure reference and the carcass stiffnesses that give
#: the relaxation lengths (Besselink et al. 2010, eqs. 17-19).
REQUIRED_MF6_EXTRA: tuple[str, ...] = ("NOMPRES", "LONGITUDINAL_STIFFNESS", "LATERAL_STIFFNESS")


def names_for(fittyp: int) -> tuple[str, ...]:
    """The .tir keys of the packed array that belong to Magic Formula version ``fittyp``
    (FITTYP included); the others keep their neutral defaults and are never written."""
    skip = MF52_ONLY if fittyp in FITTYP_MF6 else MF6_ONLY
    return tuple(k for k in NAMES if k not in skip)


def required_for(fittyp: int) -> tuple[str, ...]:
    """Required keys of version ``fittyp``."""
    return REQUIRED + (REQUIRED_MF6_EXTRA if fittyp in FITTYP_MF6 else ())


def scaling_factors_for(fittyp: int) -> tuple[str, ...]:
    """Scaling factors (L*) of version ``fittyp``."""
    keys = set(names_for(fittyp))
    return tuple(k for k in SCALING_FACTORS if k in keys)

# Index constants (keep in the order of SPEC).
LONGVL = 0
VXLOW = 1
KVLOW0 = 2
UNLOADED_RADIUS = 3
FNOMIN = 4
VERTICAL_STIFFNESS = 5
Q_FZ1 = 6
BREFF = 7
DREFF = 8
FREFF = 9
Q_RE0 = 10
Q_V1 = 11
LFZO = 12
LCX = 13
LMUX = 14
LEX = 15
LKX = 16
LHX = 17
LVX = 18
LGAX = 19
LCY = 20
LMUY = 21
LEY = 22
LKY = 23
LHY = 24
LVY = 25
LGAY = 26
LTR = 27
LRES = 28
LGAZ = 29
LXAL = 30
LYKA = 31
LVYKA = 32
LS = 33
LSGKP = 34
LSGAL = 35
LGYR = 36
LMX = 37
LVMX = 38
LMY = 39
PCX1 = 40
PDX1 = 41
PDX2 = 42
PDX3 = 43
PEX1 = 44
PEX2 = 45
PEX3 = 46
PEX4 = 47
PKX1 = 48
PKX2 = 49
PKX3 = 50
PHX1 = 51
PHX2 = 52
PVX1 = 53
PVX2 = 54
RBX1 = 55
RBX2 = 56
RCX1 = 57
REX1 = 58
REX2 = 59
RHX1 = 60
PTX1 = 61
PTX2 = 62
PTX3 = 63
PCY1 = 64
PDY1 = 65
PDY2 = 66
PDY3 = 67
PEY1 = 68
PEY2 = 69
PEY3 = 70
PEY4 = 71
PKY1 = 72
PKY2 = 73
PKY3 = 74
PHY1 = 75
PHY2 = 76
PHY3 = 77
PVY1 = 78
PVY2 = 79
PVY3 = 80
PVY4 = 81
RBY1 = 82
RBY2 = 83
RBY3 = 84
RCY1 = 85
REY1 = 86
REY2 = 87
RHY1 = 88
RHY2 = 89
RVY1 = 90
RVY2 = 91
RVY3 = 92
RVY4 = 93
RVY5 = 94
RVY6 = 95
PTY1 = 96
PTY2 = 97
QSY1 = 98
QSY2 = 99
QSY3 = 100
QSY4 = 101
FITTYP = 102
INFLPRES = 103
NOMPRES = 104
PFZ1 = 105
LONGITUDINAL_STIFFNESS = 106
LATERAL_STIFFNESS = 107
PCFX1 = 108
PCFX2 = 109
PCFX3 = 110
PCFY1 = 111
PCFY2 = 112
PCFY3 = 113
LKYC = 114
PPX1 = 115
PPX2 = 116
PPX3 = 117
PPX4 = 118
RBX3 = 119
PEY5 = 120
PKY4 = 121
PKY5 = 122
PKY6 = 123
PKY7 = 124
PPY1 = 125
PPY2 = 126
PPY3 = 127
PPY4 = 128
PPY5 = 129
RBY4 = 130
QSY5 = 131
QSY6 = 132
QSY7 = 133
QSY8 = 134
