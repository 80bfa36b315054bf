"""Numba kernel of the Magic Formula tire models MF 5.2 (PAC2002) and MF 6.1/6.2: scalar functions
for the simulator's hot loop and array loops.

Every function takes ``p``, the float64 coefficient array of
:attr:`wheelslip.tire.MagicFormula52.packed` (order: :data:`wheelslip.tire.coefficients.NAMES`,
SI units), and scalars in SI units. Signs follow ISO-W (x forward, y left, z up):

* ``kappa = (omega Re - vx) / |vx|`` (fraction), positive when driving;
* ``alpha`` (rad) with ``tan(alpha) = vcy / |vx|`` (vcy lateral velocity of the contact centre,
  positive to the left); with the usual negative ``PKY1`` a positive ``alpha`` gives a negative
  ``Fy`` (the force opposes the sideways sliding);
* ``gamma`` (rad) camber (inclination) angle.

Equations (Pacejka, *Tire and Vehicle Dynamics* 2nd ed. sect. 4.3.2 and the MF-Tyre 5.2 equation
manual; cross-checked against MFeval's FITTYP 6/21 branch):

``Fz0' = FNOMIN LFZO``, ``dfz = (Fz - Fz0')/Fz0'``, ``alpha* = tan(alpha) sgn(vx)``,
``gamma* = sin(gamma)``, ``gamma_x = gamma* LGAX``, ``gamma_y = gamma* LGAY``.

Pure longitudinal slip::

    SHx = (PHX1 + PHX2 dfz) LHX,  kx = kappa + SHx,  Cx = PCX1 LCX
    mux = (PDX1 + PDX2 dfz)(1 - PDX3 gamma_x^2) LMUX,  Dx = mux Fz
    Ex = (PEX1 + PEX2 dfz + PEX3 dfz^2)(1 - PEX4 sgn kx) LEX  (clipped to <= 1)
    Kx = Fz (PKX1 + PKX2 dfz) exp(PKX3 dfz) LKX,  Bx = Kx / (Cx Dx)
    SVx = Fz (PVX1 + PVX2 dfz) LVX LMUX
    Fx0 = Dx sin(Cx atan(Bx kx - Ex (Bx kx - atan(Bx kx)))) + SVx

Pure lateral slip::

    SHy = (PHY1 + PHY2 dfz) LHY + PHY3 gamma_y,  ay = alpha* + SHy,  Cy = PCY1 LCY
    muy = (PDY1 + PDY2 dfz)(1 - PDY3 gamma_y^2) LMUY,  Dy = muy Fz
    Ey = (PEY1 + PEY2 dfz)(1 - (PEY3 + PEY4 gamma_y) sgn ay) LEY  (clipped to <= 1)
    Ky = PKY1 Fz0' sin(2 atan(Fz / (PKY2 Fz0'))) (1 - PKY3 |gamma_y|) LKY,  By = Ky / (Cy Dy)
    SVy = Fz ((PVY1 + PVY2 dfz) LVY + (PVY3 + PVY4 dfz) gamma_y) LMUY
    Fy0 = Dy sin(Cy atan(By ay - Ey (By ay - atan(By ay)))) + SVy

Combined slip (weighting functions)::

    Bxa = RBX1 cos(atan(RBX2 kappa)) LXAL,  Cxa = RCX1,  Exa = REX1 + REX2 dfz <= 1,  SHxa = RHX1
    as = alpha* + SHxa,  Gxa = cos(Cxa atan(Bxa as - Exa (Bxa as - atan(Bxa as)))) / (same, as=SHxa)
    Fx = Gxa Fx0
    Byk = RBY1 cos(atan(RBY2 (alpha* - RBY3))) LYKA   Cyk = RCY1   Eyk = REY1 + REY2 dfz <= 1
    SHyk = RHY1 + RHY2 dfz, ks = kappa + SHyk, Gyk = cos(Cyk atan(Byk ks - ...)) / (same at SHyk)
    DVyk = muy Fz (RVY1 + RVY2 dfz + RVY3 gamma_y) cos(atan(RVY4 alpha*))
    SVyk = DVyk sin(RVY5 atan(RVY6 kappa)) LVYKA
    Fy = Gyk Fy0 + SVyk

``sin(2 atan x)`` is evaluated as ``2x / (1 + x^2)`` and ``cos(atan x)`` as ``1/sqrt(1 + x^2)``
(exact identities, fewer transcendental calls); the tests' hand-written oracle uses the book's
forms.

MF 6.1/6.2 (FITTYP 61/62; Pacejka, *Tire and Vehicle Dynamics* 3rd ed. sect. 4.3.2, eqs.
4.E1-4.E67 without turn slip, zeta = 1; Besselink, Schmeitz & Pacejka 2010). One kernel: ``_mf``
takes a compile-time constant ``v6`` and the array loop and the scalar functions dispatch on
``FITTYP`` once, so the MF 5.2 code is unchanged operation for operation. Where MF 6.x differs::

    dpi = (INFLPRES - NOMPRES) / NOMPRES,  gamma* = sin(gamma),  no LGAX/LGAY
    mux = (PDX1 + PDX2 dfz)(1 + PPX3 dpi + PPX4 dpi^2)(1 - PDX3 gamma^2) LMUX             (4.E13)
    Kx  = Fz (PKX1 + PKX2 dfz) exp(PKX3 dfz)(1 + PPX1 dpi + PPX2 dpi^2) LKX                (4.E15)
    muy = (PDY1 + PDY2 dfz)(1 + PPY3 dpi + PPY4 dpi^2)(1 - PDY3 gamma*^2) LMUY            (4.E23)
    Ey  = (PEY1 + PEY2 dfz)(1 + PEY5 gamma*^2 - (PEY3 + PEY4 gamma*) sgn ay) LEY <= 1      (4.E24)
    Ky  = PKY1 Fz0' (1 + PPY1 dpi)(1 - PKY3 |gamma*|)
          sin(PKY4 atan(Fz / ((PKY2 + PKY5 gamma*^2)(1 + PPY2 dpi) Fz0'))) LKY             (4.E25)
    SVyg = Fz (PVY3 + PVY4 dfz) gamma* LKYC LMUY,  SVy = Fz (PVY1 + PVY2 dfz) LVY LMUY + SVyg
    Kyg0 = Fz (PKY6 + PKY7 dfz)(1 + PPY5 dpi) LKYC                                         (4.E30)
    SHy = (PHY1 + PHY2 dfz) LHY + (Kyg0 gamma* - SVyg) / (Ky + eps sgn Ky)                 (4.E27)
    Bxa = (RBX1 + RBX3 gamma*^2) cos(atan(RBX2 kappa)) LXAL                                (4.E54)
    Byk = (RBY1 + RBY4 gamma*^2) cos(atan(RBY2 (alpha* - RBY3))) LYKA                      (4.E62)

``lambda'_mu`` (4.E8) is taken with ``A_mu = 1`` (= LMUX, LMUY; as MFeval and TNO MF-Tyre, so a
road friction factor scales the whole curve); LMUV (friction falling with slip speed) is not
modelled. Rolling resistance, relaxation lengths and rolling radius of MF 6.x: see
:func:`rolling_resistance_moment`, :func:`relaxation_lengths`, :func:`effective_rolling_radius`.

Low speed (MF-Tyre / MFeval): for ``|vx| < VXLOW`` the shifts SHx, SVx, SHy, SVy are multiplied by
``1 - W``, ``W = (1 + cos(pi |vx| / VXLOW)) / 2``, so that a standing tire with zero slip carries
no force. No reverse-driving sign flips are applied (kappa's ISO definition already gives the
physically correct sign of Fx when vx < 0).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .. import jit_cache
from ..aot import VERSIONS, ahead, ahead_versions
from ..jit import imported, njit
from . import fastmath as fm
from .coefficients import (
    BREFF,
    DREFF,
    FITTYP,
    FNOMIN,
    FREFF,
    INFLPRES,
    KVLOW0,
    LATERAL_STIFFNESS,
    LCX,
    LCY,
    LEX,
    LEY,
    LFZO,
    LGAX,
    LGAY,
    LHX,
    LHY,
    LKX,
    LKY,
    LKYC,
    LMUX,
    LMUY,
    LMY,
    LONGITUDINAL_STIFFNESS,
    LONGVL,
    LSGAL,
    LSGKP,
    LVX,
    LVY,
    LVYKA,
    LXAL,
    LYKA,
    N_COEF,
    NOMPRES,
    PCFX1,
    PCFX2,
    PCFX3,
    PCFY1,
    PCFY2,
    PCFY3,
    PCX1,
    PCY1,
    PDX1,
    PDX2,
    PDX3,
    PDY1,
    PDY2,
    PDY3,
    PEX1,
    PEX2,
    PEX3,
    PEX4,
    PEY1,
    PEY2,
    PEY3,
    PEY4,
    PEY5,
    PFZ1,
    PHX1,
    PHX2,
    PHY1,
    PHY2,
    PHY3,
    PKX1,
    PKX2,
    PKX3,
    PKY1,
    PKY2,
    PKY3,
    PKY4,
    PKY5,
    PKY6,
    PKY7,
    PPX1,
    PPX2,
    PPX3,
    PPX4,
    PPY1,
    PPY2,
    PPY3,
    PPY4,
    PPY5,
    PTX1,
    PTX2,
    PTX3,
    PTY1,
    PTY2,
    PVX1,
    PVX2,
    PVY1,
    PVY2,
    PVY3,
    PVY4,
    Q_FZ1,
    Q_RE0,
    Q_V1,
    QSY1,
    QSY2,
    QSY3,
    QSY4,
    QSY5,
    QSY6,
    QSY7,
    QSY8,
    RBX1,
    RBX2,
    RBX3,
    RBY1,
    RBY2,
    RBY3,
    RBY4,
    RCX1,
    RCY1,
    REX1,
    REX2,
    REY1,
    REY2,
    RHX1,
    RHY1,
    RHY2,
    RVY1,
    RVY2,
    RVY3,
    RVY4,
    RVY5,
    RVY6,
    UNLOADED_RADIUS,
    VERTICAL_STIFFNESS,
    VXLOW,
)

prange = imported("numba", "prange")
to_fixed_tuple = imported("numba.np.unsafe.ndarray", "to_fixed_tuple")

# error_model="numpy": IEEE inf/NaN instead of Python ZeroDivisionError checks, which would
# block vectorisation (no division here has a zero denominator for a valid tire file). No
# reference counting (nothing here allocates): see :data:`wheelslip.jit_cache.NO_NRT`.
_JIT: dict[str, Any] = {"cache": True, "error_model": "numpy", **jit_cache.NO_NRT}
#: LLVM alwaysinline for the per-point functions, so that array loops see one body (and the
#: constant ``scalar`` flag folds away)
_JIT_INLINE: dict[str, Any] = {**_JIT, "forceinline": True}
#: ... for those only compiled code calls (no wrappers, :data:`wheelslip.jit_cache.INNER`)
_JIT_INNER: dict[str, Any] = {**_JIT_INLINE, **jit_cache.INNER}

#: Small number protecting the denominators of Bx and By (Pacejka 2nd ed. eq. 4.E6a).
EPS = 1e-6
#: Relaxation lengths are evaluated at no less than this fraction of Fz0' (m stays > 0 in the air).
SIGMA_FZ_FLOOR = 0.05
#: FITTYP above this is MF 6.x (61, 62); MF 5.2 is 6 or 21.
MF6_FITTYP_MIN = 60.5


@njit(**_JIT_INNER)
def _sgn(x):
    return 1.0 if x >= 0.0 else -1.0


@njit(**_JIT_INNER)
def _low_speed_weight(vx, vxlow, scalar):
    avx = abs(vx)
    if vxlow <= 0.0 or avx >= vxlow:
        return 1.0
    return 1.0 - 0.5 * (1.0 + fm.cos_k(math.pi * avx / vxlow, scalar))


@njit(**_JIT_INLINE)
def low_speed_weight(vx, vxlow):
    """Smooth low-speed factor ``1 - W`` in [0, 1]: 0 at standstill, 1 for ``|vx| >= VXLOW``."""
    return _low_speed_weight(vx, vxlow, True)


@njit(**_JIT_INLINE)
def is_mf6(p):
    """True for an MF 6.1/6.2 coefficient array (FITTYP 61/62), False for MF 5.2."""
    return p[FITTYP] > MF6_FITTYP_MIN


@njit(**_JIT_INNER)
def _pressure_increment(p, v6):
    """``dpi = (p - p0)/p0`` (MF 6.x, 3rd ed. 4.E2b; INFLPRES 0 means NOMPRES); 0 for MF 5.2."""
    if not v6:
        return 0.0
    pi = p[INFLPRES]
    if pi <= 0.0:
        return 0.0
    return (pi - p[NOMPRES]) / p[NOMPRES]


@njit(**_JIT_INNER)
def _stiffnesses(p, fz, fz0, dfz, gy, dpi, scalar, v6):
    """Longitudinal slip stiffness Kx (N) and cornering stiffness Ky (N/rad) at load ``fz``.

    MF 5.2: ``Kx = Fz (PKX1 + PKX2 dfz) exp(PKX3 dfz) LKX``,
    ``Ky = PKY1 Fz0' sin(2 atan(Fz/(PKY2 Fz0'))) (1 - PKY3 |gamma_y|) LKY``.
    MF 6.x (3rd ed. 4.E15, 4.E25): ``Kx`` times ``(1 + PPX1 dpi + PPX2 dpi^2)``;
    ``Ky = PKY1 Fz0' (1 + PPY1 dpi)(1 - PKY3 |gamma*|)
    sin(PKY4 atan(Fz / ((PKY2 + PKY5 gamma*^2)(1 + PPY2 dpi) Fz0'))) LKY``.
    """
    kxk = fz * (p[PKX1] + p[PKX2] * dfz) * fm.exp_k(p[PKX3] * dfz, scalar) * p[LKX]
    if v6:
        kxk = kxk * (1.0 + p[PPX1] * dpi + p[PPX2] * dpi * dpi)
        x6 = fz / ((p[PKY2] + p[PKY5] * gy * gy) * (1.0 + p[PPY2] * dpi) * fz0)
        sk = fm.sin_k(p[PKY4] * fm.atan_k(x6, scalar), scalar)
        kya = p[PKY1] * fz0 * (1.0 + p[PPY1] * dpi) * (1.0 - p[PKY3] * abs(gy)) * sk * p[LKY]
    else:
        xk = fz / (p[PKY2] * fz0)
        kya = p[PKY1] * fz0 * (2.0 * xk / (1.0 + xk * xk)) * (1.0 - p[PKY3] * abs(gy)) * p[LKY]
    return kxk, kya


@njit(**_JIT_INNER)
def _mf(p, fz, kappa, alpha_s, gamma, gamma_s, red, scalar, v6):
    """Combined-slip Fx, Fy from kappa, alpha* = tan(alpha) sgn(vx), gamma (rad), gamma* =
    sin(gamma) and the low-speed shift factor ``red``. Returns (fx, fy, mux, muy). ``p``: packed
    array or its tuple.
    ``scalar`` (constant): fast-path branches in the elementary functions (scalar callers) or
    branch-free code (array loops, vectorised); see :func:`fastmath.atan_k`. Same values.
    ``v6`` (constant): MF 6.1/6.2 terms (inflation pressure, camber terms of MF 6.x) instead of
    the MF 5.2 ones; with ``v6`` False the compiled code is the MF 5.2 kernel, operation for
    operation (the MF 6 branches fold away at compile time)."""
    if fz <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    fz0 = p[FNOMIN] * p[LFZO]
    dfz = (fz - fz0) / fz0
    if v6:
        gm = gamma  # 4.E13 has gamma, not gamma* (as MFeval); no LGAX/LGAY in MF 6.x
        gx = gamma_s
        gy = gamma_s
    else:
        gx = gamma_s * p[LGAX]
        gm = gx
        gy = gamma_s * p[LGAY]
    dpi = _pressure_increment(p, v6)

    # The four Magic-Formula chains (Fx0, Fy0, Gxa, Gyk) are independent; they are written
    # level by level (all inner atans, then all outer atans, then sin/cos) so that the CPU
    # overlaps their latencies in the scalar plant. Same operations as the equations above.
    kxk, kya = _stiffnesses(p, fz, fz0, dfz, gy, dpi, scalar, v6)

    # ---- pure longitudinal: coefficients
    shx = (p[PHX1] + p[PHX2] * dfz) * p[LHX] * red
    kx = kappa + shx
    cx = p[PCX1] * p[LCX]
    mux = (p[PDX1] + p[PDX2] * dfz) * (1.0 - p[PDX3] * gm * gm) * p[LMUX]
    if v6:
        mux = mux * (1.0 + p[PPX3] * dpi + p[PPX4] * dpi * dpi)  # 4.E13
    dx = mux * fz
    ex = (p[PEX1] + p[PEX2] * dfz + p[PEX3] * dfz * dfz) * (1.0 - p[PEX4] * _sgn(kx)) * p[LEX]
    if ex > 1.0:
        ex = 1.0
    bx = kxk / (cx * dx + EPS * _sgn(dx))
    svx = fz * (p[PVX1] + p[PVX2] * dfz) * p[LVX] * p[LMUX] * red
    bk = bx * kx

    # ---- pure lateral: coefficients
    if v6:
        # camber: 4.E28 SVyg, 4.E30 Kyg0, shift 4.E27 (zeta = 1, no turn slip)
        svyg = fz * (p[PVY3] + p[PVY4] * dfz) * gy * p[LKYC] * p[LMUY]
        kyg0 = fz * (p[PKY6] + p[PKY7] * dfz) * (1.0 + p[PPY5] * dpi) * p[LKYC]
        shy = (
            (p[PHY1] + p[PHY2] * dfz) * p[LHY] + (kyg0 * gy - svyg) / (kya + EPS * _sgn(kya))
        ) * red
        svy = (fz * (p[PVY1] + p[PVY2] * dfz) * p[LVY] * p[LMUY] + svyg) * red  # 4.E29
    else:
        shy = ((p[PHY1] + p[PHY2] * dfz) * p[LHY] + p[PHY3] * gy) * red
        svy = (
            fz * ((p[PVY1] + p[PVY2] * dfz) * p[LVY] + (p[PVY3] + p[PVY4] * dfz) * gy)
            * p[LMUY] * red
        )
    ay = alpha_s + shy
    cy = p[PCY1] * p[LCY]
    muy = (p[PDY1] + p[PDY2] * dfz) * (1.0 - p[PDY3] * gy * gy) * p[LMUY]
    if v6:
        muy = muy * (1.0 + p[PPY3] * dpi + p[PPY4] * dpi * dpi)  # 4.E23
    dy = muy * fz
    if v6:  # 4.E24
        ey = (
            (p[PEY1] + p[PEY2] * dfz)
            * (1.0 + p[PEY5] * gy * gy - (p[PEY3] + p[PEY4] * gy) * _sgn(ay)) * p[LEY]
        )
    else:
        ey = (p[PEY1] + p[PEY2] * dfz) * (1.0 - (p[PEY3] + p[PEY4] * gy) * _sgn(ay)) * p[LEY]
    if ey > 1.0:
        ey = 1.0
    by = kya / (cy * dy + EPS * _sgn(dy))
    ba = by * ay

    # ---- combined: weighting-function coefficients
    rbx2k = p[RBX2] * kappa
    rbx1 = p[RBX1]
    if v6:
        rbx1 = rbx1 + p[RBX3] * gx * gx  # 4.E54
    bxa = rbx1 / math.sqrt(1.0 + rbx2k * rbx2k) * p[LXAL]
    cxa = p[RCX1]
    exa = p[REX1] + p[REX2] * dfz
    if exa > 1.0:
        exa = 1.0
    shxa = p[RHX1]
    u = bxa * (alpha_s + shxa)
    rby2a = p[RBY2] * (alpha_s - p[RBY3])
    rby1 = p[RBY1]
    if v6:
        rby1 = rby1 + p[RBY4] * gy * gy  # 4.E62
    byk = rby1 / math.sqrt(1.0 + rby2a * rby2a) * p[LYKA]
    cyk = p[RCY1]
    eyk = p[REY1] + p[REY2] * dfz
    if eyk > 1.0:
        eyk = 1.0
    shyk = p[RHY1] + p[RHY2] * dfz
    v = byk * (kappa + shyk)

    # ---- the four chains, level by level
    abk = fm.atan_k(bk, scalar)
    aba = fm.atan_k(ba, scalar)
    au = fm.atan_k(u, scalar)
    av = fm.atan_k(v, scalar)
    abk = fm.atan_k(bk - ex * (bk - abk), scalar)
    aba = fm.atan_k(ba - ey * (ba - aba), scalar)
    au = fm.atan_k(u - exa * (u - au), scalar)
    av = fm.atan_k(v - eyk * (v - av), scalar)
    fx0 = dx * fm.sin_k(cx * abk, scalar) + svx
    fy0 = dy * fm.sin_k(cy * aba, scalar) + svy
    gxa = fm.cos_k(cxa * au, scalar)
    gyk = fm.cos_k(cyk * av, scalar)

    if shxa != 0.0:
        u0 = bxa * shxa
        a0 = fm.atan_k(u0 - exa * (u0 - fm.atan_k(u0, scalar)), scalar)
        gxa = gxa / fm.cos_k(cxa * a0, scalar)
    fx = gxa * fx0
    if shyk != 0.0:
        v0 = byk * shyk
        a0 = fm.atan_k(v0 - eyk * (v0 - fm.atan_k(v0, scalar)), scalar)
        gyk = gyk / fm.cos_k(cyk * a0, scalar)
    rvy4a = p[RVY4] * alpha_s
    dvyk = muy * fz * (p[RVY1] + p[RVY2] * dfz + p[RVY3] * gy) / math.sqrt(1.0 + rvy4a * rvy4a)
    svyk = 0.0
    if dvyk != 0.0 and p[RVY5] != 0.0:
        svyk = dvyk * fm.sin_k(p[RVY5] * fm.atan_k(p[RVY6] * kappa, scalar), scalar) * p[LVYKA]
    fy = gyk * fy0 + svyk
    return fx, fy, mux, muy


@njit(**_JIT_INLINE)
def combined_forces(p, fz, kappa, alpha, gamma, vx):
    """MF 5.2 combined-slip forces (steady state).

    Parameters
    ----------
    p : ndarray
        Packed coefficients (SI).
    fz : float
        Vertical load (N); ``fz <= 0`` gives zero force.
    kappa : float
        ISO longitudinal slip ``(omega Re - vx)/|vx|`` (-).
    alpha, gamma : float
        Slip angle and camber angle (rad).
    vx : float
        Longitudinal speed of the wheel centre (m/s); only its sign and, below VXLOW, the shift
        reduction use it.

    Returns
    -------
    fx, fy : float
        Longitudinal and lateral force (N, ISO-W).
    """
    return _combined_forces(p, fz, kappa, alpha, gamma, vx, True)


@njit(**_JIT_INNER)
def _combined_forces_v(p, fz, kappa, alpha, gamma, vx, scalar, v6):
    alpha_s = fm.tan(alpha) * _sgn(vx)
    gamma_s = fm.sin_k(gamma, scalar)
    red = _low_speed_weight(vx, p[VXLOW], scalar)
    fx, fy, _, _ = _mf(p, fz, kappa, alpha_s, gamma, gamma_s, red, scalar, v6)
    return fx, fy


@njit(**_JIT_INNER)
def _combined_forces(p, fz, kappa, alpha, gamma, vx, scalar):
    if is_mf6(p):
        return _combined_forces_v(p, fz, kappa, alpha, gamma, vx, scalar, True)
    return _combined_forces_v(p, fz, kappa, alpha, gamma, vx, scalar, False)


@njit(**_JIT_INLINE)
def apply_road_friction(out, p, mu):
    """Road friction ``mu`` (-) multiplies the tire's LMUX and LMUY: ``out[LMUX] = p[LMUX] mu``,
    ``out[LMUY] = p[LMUY] mu`` (the other entries of ``out`` untouched; ``out`` may be ``p``).
    The one statement of the rule, for the vehicle, the optimal slip and the figures."""
    out[LMUX] = p[LMUX] * mu
    out[LMUY] = p[LMUY] * mu


@njit(**_JIT)
def peak_friction(p, fz, gamma):
    """Peak friction factors ``(mux, muy) = (Dx/Fz, Dy/Fz)`` (-) at load ``fz`` (N) and camber
    ``gamma`` (rad), scaling factors (and for MF 6.x the inflation pressure) included."""
    if is_mf6(p):
        return peak_friction_v(p, fz, gamma, True)
    return peak_friction_v(p, fz, gamma, False)


@njit(**_JIT_INLINE)
def peak_friction_v(p, fz, gamma, v6):
    """:func:`peak_friction` of the version ``v6`` (constant)."""
    _, _, mux, muy = _mf(p, fz, 0.0, 0.0, gamma, fm.sin(gamma), 1.0, True, v6)
    return mux, muy


@njit(**_JIT)
def slip_stiffnesses(p, fz, gamma):
    """Longitudinal slip stiffness Kx (N per unit slip, > 0) and cornering stiffness Ky (N/rad,
    negative for the usual PKY1 < 0) at load ``fz`` (N) and camber ``gamma`` (rad)."""
    if is_mf6(p):
        return slip_stiffnesses_v(p, fz, fm.sin(gamma), True)
    return slip_stiffnesses_v(p, fz, fm.sin(gamma), False)


# ---- version-constant forms ----------------------------------------------------------------
# ``f_v(..., v6)`` with a constant ``v6`` is the straight-line code of one version (forceinline,
# the other branch folds away); ``f(...)`` picks the version from FITTYP. A caller that knows the
# version for a whole computation (the plant's right-hand side) calls ``f_v`` directly: a
# run-time version branch inside these small functions costs the plant ~10 % (measured).


@njit(**_JIT_INLINE)
def slip_stiffnesses_v(p, fz, gamma_s, v6):
    """:func:`slip_stiffnesses` of the version ``v6`` (constant), from ``gamma_s = sin(gamma)``
    (:func:`fastmath.sin`; the plant computes it once per camber)."""
    if fz <= 0.0:
        return 0.0, 0.0
    fz0 = p[FNOMIN] * p[LFZO]
    dfz = (fz - fz0) / fz0
    if v6:
        # ``v6`` (True here) rather than the literal True: the branch is typed for MF 5.2 too
        # (numba does not prune it), and then asks for no extra compilation
        dpi = _pressure_increment(p, v6)
        return _stiffnesses(p, fz, fz0, dfz, gamma_s, dpi, True, v6)
    gy = gamma_s * p[LGAY]
    kxk = fz * (p[PKX1] + p[PKX2] * dfz) * fm.exp(p[PKX3] * dfz) * p[LKX]
    xk = fz / (p[PKY2] * fz0)
    kya = p[PKY1] * fz0 * (2.0 * xk / (1.0 + xk * xk)) * (1.0 - p[PKY3] * abs(gy)) * p[LKY]
    return kxk, kya


@njit(**_JIT)
def rolling_resistance_moment(p, fz, fx, vx, gamma=0.0):
    """Rolling-resistance moment My (N m, ISO-W; negative when rolling forward).

    MF 5.2: ``My = -sgn(vx) (1 - W(vx)) R0 Fz (QSY1 + QSY2 Fx/Fz0 + QSY3 |vx/V0| + QSY4 (vx/V0)^4)
    LMY`` with ``Fz0 = FNOMIN``, ``V0 = LONGVL`` and the low-speed factor ``1 - W`` of
    :func:`low_speed_weight` making the sign change at standstill smooth (My = 0 at vx = 0).

    MF 6.x (Besselink, Schmeitz & Pacejka 2010, eq. A48; the same sign and low-speed factor):
    ``My = -sgn(vx) (1 - W) R0 Fz0 LMY (QSY1 + QSY2 Fx/Fz0 + QSY3 |vx/V0| + QSY4 (vx/V0)^4
    + (QSY5 + QSY6 Fz/Fz0) gamma^2) (Fz/Fz0)^QSY7 (p/p0)^QSY8``, ``gamma`` the camber (rad).
    """
    if is_mf6(p):
        return rolling_resistance_moment_v(p, fz, fx, vx, gamma, True)
    return rolling_resistance_moment_v(p, fz, fx, vx, gamma, False)


@njit(**_JIT_INLINE)
def rolling_resistance_moment_v(p, fz, fx, vx, gamma, v6):
    """:func:`rolling_resistance_moment` of the version ``v6`` (constant)."""
    if fz <= 0.0:
        return 0.0
    v = vx / p[LONGVL]
    if v6:
        fz0 = p[FNOMIN]
        pr = 1.0 if p[INFLPRES] <= 0.0 else p[INFLPRES] / p[NOMPRES]
        my = (
            p[UNLOADED_RADIUS] * fz0 * p[LMY]
            * (p[QSY1] + p[QSY2] * fx / fz0 + p[QSY3] * abs(v) + p[QSY4] * v * v * v * v
               + (p[QSY5] + p[QSY6] * fz / fz0) * gamma * gamma)
            * (fz / fz0) ** p[QSY7] * pr ** p[QSY8]
        )
        return -_sgn(vx) * low_speed_weight(vx, p[VXLOW]) * my
    my = (
        p[UNLOADED_RADIUS]
        * fz
        * (p[QSY1] + p[QSY2] * fx / p[FNOMIN] + p[QSY3] * abs(v) + p[QSY4] * v * v * v * v)
        * p[LMY]
    )
    return -_sgn(vx) * low_speed_weight(vx, p[VXLOW]) * my


@njit(**_JIT_INLINE)
def carcass_stiffnesses(p, fz):
    """MF 6.x overall carcass stiffnesses (N/m), Besselink et al. 2010 eqs. 17-18:
    ``Cx = LONGITUDINAL_STIFFNESS (1 + PCFX1 dfz + PCFX2 dfz^2)(1 + PCFX3 dpi)`` and
    ``Cy = LATERAL_STIFFNESS (1 + PCFY1 dfz + PCFY2 dfz^2)(1 + PCFY3 dpi)``."""
    fz0 = p[FNOMIN] * p[LFZO]
    dfz = (fz - fz0) / fz0
    dpi = _pressure_increment(p, True)
    cx = p[LONGITUDINAL_STIFFNESS] * (1.0 + p[PCFX1] * dfz + p[PCFX2] * dfz * dfz)
    cy = p[LATERAL_STIFFNESS] * (1.0 + p[PCFY1] * dfz + p[PCFY2] * dfz * dfz)
    return cx * (1.0 + p[PCFX3] * dpi), cy * (1.0 + p[PCFY3] * dpi)


@njit(**_JIT)
def relaxation_lengths(p, fz, gamma):
    """Relaxation lengths (m).

    MF 5.2: ``sigma_kappa = Fz (PTX1 + PTX2 dfz) exp(-PTX3 dfz) (R0 / Fz0) LSGKP`` and
    ``sigma_alpha = PTY1 sin(2 atan(Fz / (PTY2 Fz0 LFZO))) (1 - PKY3 |gamma_y|) R0 LFZO LSGAL``,
    ``Fz0 = FNOMIN``. MF 6.x (Besselink et al. 2010, eq. 19): ``sigma_kappa = Kx / Cx``,
    ``sigma_alpha = |Ky| / Cy`` with the carcass stiffnesses of :func:`carcass_stiffnesses`.
    Fz is floored at ``SIGMA_FZ_FLOOR * Fz0'`` so that the lengths stay positive for a wheel in
    the air (the transient-slip ODE needs sigma > 0).
    """
    if is_mf6(p):
        return relaxation_lengths_v(p, fz, fm.sin(gamma), True)
    return relaxation_lengths_v(p, fz, fm.sin(gamma), False)


@njit(**_JIT_INLINE)
def relaxation_lengths_v(p, fz, gamma_s, v6):
    """:func:`relaxation_lengths` of the version ``v6`` (constant), from ``gamma_s =
    sin(gamma)``. ``exp(-PTX3 dfz)`` is 1 (exactly) for the usual PTX3 = 0 and is then not
    evaluated."""
    fz0 = p[FNOMIN]
    fz0p = fz0 * p[LFZO]
    fze = max(fz, SIGMA_FZ_FLOOR * fz0p)
    if v6:
        kxk, kya = slip_stiffnesses_v(p, fze, gamma_s, v6)  # v6 (True): see slip_stiffnesses_v
        cx, cy = carcass_stiffnesses(p, fze)
        return abs(kxk) / cx, abs(kya) / cy
    dfz = (fze - fz0p) / fz0p
    r0 = p[UNLOADED_RADIUS]
    ex = 1.0 if p[PTX3] == 0.0 else fm.exp(-p[PTX3] * dfz)
    sk = fze * (p[PTX1] + p[PTX2] * dfz) * ex * (r0 / fz0) * p[LSGKP]
    x = fze / (p[PTY2] * fz0p)
    gy = gamma_s * p[LGAY]
    sa = p[PTY1] * (2.0 * x / (1.0 + x * x)) * (1.0 - p[PKY3] * abs(gy)) * r0 * p[LFZO] * p[LSGAL]
    return sk, sa


@njit(**_JIT)
def transient_slip_rates(p, fz, gamma, kappa_t, alpha_t, vsx, vsy, vx):
    """Time derivatives of the transient slips (1/s), first-order relaxation.

    ``sigma_kappa d(kappa')/dt + |vx| kappa' = -vsx`` and
    ``sigma_alpha d(alpha')/dt + |vx| alpha' = vsy``,
    with ``vsx = vx - omega Re`` (ISO longitudinal slip speed, positive when braking) and ``vsy``
    the lateral slip speed of the contact centre (m/s, positive to the left, = vcy). The steady
    states are ``kappa' = -vsx/|vx| = kappa`` and ``alpha' = vsy/|vx| = tan(alpha)`` (ISO-W, the
    sign convention of :func:`combined_forces`). Nothing divides by vx, so the equations hold
    down to standstill (Pacejka 3rd ed. sect. 7.2, single contact point model).

    Returns
    -------
    dkappa_t, dalpha_t : float
        d(kappa')/dt and d(alpha')/dt (1/s). ``alpha'`` is a tangent (alpha* of the MF).
    """
    if is_mf6(p):
        return transient_slip_rates_v(p, fz, fm.sin(gamma), kappa_t, alpha_t, vsx, vsy, vx, True)
    return transient_slip_rates_v(p, fz, fm.sin(gamma), kappa_t, alpha_t, vsx, vsy, vx, False)


@njit(**_JIT_INLINE)
def transient_slip_rates_v(p, fz, gamma_s, kappa_t, alpha_t, vsx, vsy, vx, v6):
    """:func:`transient_slip_rates` of the version ``v6`` (constant), from ``gamma_s =
    sin(gamma)``."""
    sk, sa = relaxation_lengths_v(p, fz, gamma_s, v6)
    avx = abs(vx)
    return (-vsx - avx * kappa_t) / sk, (vsy - avx * alpha_t) / sa


@njit(**_JIT)
def low_speed_damping(p, vx):
    """Low-speed damping coefficient (N s/m): ``k_Vlow = KVLOW0 (1 + cos(pi |vx|/VXLOW)) / 2``
    for ``|vx| < VXLOW`` and 0 above (Pacejka 3rd ed. sect. 7.2, MF-Swift)."""
    vxlow = p[VXLOW]
    avx = abs(vx)
    if vxlow <= 0.0 or avx >= vxlow:
        return 0.0
    return p[KVLOW0] * 0.5 * (1.0 + fm.cos(math.pi * avx / vxlow))


@njit(**_JIT)
def low_speed_forces(p, fz, kappa_t, alpha_t, gamma, vx, vsx, vsy):
    """Forces (N) from the transient slips, with MF-Tyre's low-speed damping below VXLOW.

    At low speed the relaxation model reduces to an undamped spring (the carcass stiffness
    ``Kx/sigma_kappa``), so a standing wheel would oscillate. Following Pacejka (*Tire and Vehicle
    Dynamics* 3rd ed., sect. 7.2 "low speed" and MF-Swift), the transient slips get an artificial
    damping term that fades out smoothly with speed::

        k_Vlow     = KVLOW0 (1 + cos(pi |vx| / VXLOW)) / 2      for |vx| < VXLOW, else 0
        kappa'_d   = kappa' - k_Vlow vsx / Kx                      (Kx  > 0: slip stiffness)
        alpha'_d   = alpha' - k_Vlow vsy / Ky                      (Ky  < 0: cornering stiffness)

    so that in the linear range ``Fx ~ Kx kappa' - k_Vlow vsx`` and ``Fy ~ Ky alpha' - k_Vlow vsy``
    (a viscous damper on the slip speed, parallel to the carcass spring). The forces are the
    combined-slip forces of :func:`combined_forces` evaluated at ``kappa'_d`` and
    ``alpha* = alpha'_d`` (the damping therefore saturates with the friction limit), with the
    low-speed shift reduction of MF-Tyre/MFeval (SHx, SVx, SHy, SVy times ``1 - W(vx)``).
    Above VXLOW the result equals ``combined_forces(p, fz, kappa', atan(alpha'), gamma, vx)``.
    KVLOW0 is a wheelslip extension of the .tir [MODEL] section (default 3000 N s/m).
    """
    if is_mf6(p):
        return low_speed_forces_v(p, fz, kappa_t, alpha_t, gamma, fm.sin(gamma), vx, vsx, vsy, True)
    return low_speed_forces_v(p, fz, kappa_t, alpha_t, gamma, fm.sin(gamma), vx, vsx, vsy, False)


@njit(**_JIT_INLINE)
def low_speed_forces_v(p, fz, kappa_t, alpha_t, gamma, gamma_s, vx, vsx, vsy, v6):
    """:func:`low_speed_forces` of the version ``v6`` (constant), ``gamma_s = sin(gamma)``."""
    if fz <= 0.0:
        return 0.0, 0.0
    kv = low_speed_damping(p, vx)
    k_d = kappa_t
    a_d = alpha_t
    if kv > 0.0:
        kx, ky = slip_stiffnesses_v(p, fz, gamma_s, v6)
        if kx != 0.0:
            k_d = kappa_t - kv * vsx / kx
        if ky != 0.0:
            a_d = alpha_t - kv * vsy / ky
    red = low_speed_weight(vx, p[VXLOW])
    fx, fy, _, _ = _mf(p, fz, k_d, a_d * _sgn(vx), gamma, gamma_s, red, True, v6)
    return fx, fy


@njit(**_JIT)
def vertical_stiffness(p):
    """Vertical stiffness Cz (N/m): VERTICAL_STIFFNESS, else ``Q_FZ1 FNOMIN / R0``, else the
    stiffness that gives a 3 % R0 deflection at FNOMIN; for MF 6.x times ``1 + PFZ1 dpi``
    (inflation pressure, Besselink et al. 2010 eq. 5)."""
    if is_mf6(p):
        return vertical_stiffness_v(p, True)
    return vertical_stiffness_v(p, False)


@njit(**_JIT_INLINE)
def vertical_stiffness_v(p, v6):
    """:func:`vertical_stiffness` of the version ``v6`` (constant)."""
    cz = p[VERTICAL_STIFFNESS]
    if not cz > 0.0:
        if p[Q_FZ1] > 0.0:
            cz = p[Q_FZ1] * p[FNOMIN] / p[UNLOADED_RADIUS]
        else:
            cz = p[FNOMIN] / (0.03 * p[UNLOADED_RADIUS])
    if v6:
        cz = cz * (1.0 + p[PFZ1] * _pressure_increment(p, v6))  # v6 (True): see slip_stiffnesses_v
    return cz


@njit(**_JIT)
def effective_rolling_radius(p, fz, omega):
    """Effective rolling radius Re (m), MF 5.2 and MF 6.x (Besselink et al. 2010 eqs. 1, 7).

    ``R_omega = R0 (Q_RE0 + Q_V1 (omega R0 / V0)^2)`` and
    ``Re = R_omega - (Fz0/Cz) (DREFF atan(BREFF Fz/Fz0) + FREFF Fz/Fz0)``, Fz0 = FNOMIN, Cz from
    :func:`vertical_stiffness`. If DREFF and FREFF are both 0 (not in the file), falls back to
    ``Re = R_omega - Fz/(3 Cz)`` (Pacejka 2nd ed. sect. 2.2: Re ~ R0 - rho/3). Fz < 0 counts as 0.
    """
    if is_mf6(p):
        return effective_rolling_radius_v(p, fz, omega, True)
    return effective_rolling_radius_v(p, fz, omega, False)


@njit(**_JIT_INLINE)
def effective_rolling_radius_v(p, fz, omega, v6):
    """:func:`effective_rolling_radius` of the version ``v6`` (constant)."""
    r0 = p[UNLOADED_RADIUS]
    fz0 = p[FNOMIN]
    fzp = max(fz, 0.0)
    cz = vertical_stiffness_v(p, v6)
    w = omega * r0 / p[LONGVL]
    r_om = r0 * (p[Q_RE0] + p[Q_V1] * w * w)
    if p[DREFF] == 0.0 and p[FREFF] == 0.0:
        return r_om - fzp / (3.0 * cz)
    return r_om - (fz0 / cz) * (p[DREFF] * fm.atan(p[BREFF] * fzp / fz0) + p[FREFF] * fzp / fz0)


def _array_loop_of(v6: bool):
    """The compiled loop of :func:`combined_forces_array` for tire version ``v6`` (a closure over
    the constant: only the version in use compiles, and numba caches the two apart)."""

    @njit(**_JIT)
    def combined_forces_loop(p, fz, kappa, alpha, gamma, vx, out_fx, out_fy):
        # p: one parameter set a row, out_fx/out_fy: one row each (2-D, C order)
        for r in range(p.shape[0]):
            # the coefficients in a tuple (registers): loads from ``p`` could alias the
            # outputs, which would keep LLVM from hoisting and vectorising them
            c = to_fixed_tuple(p[r], N_COEF)
            ox, oy = out_fx[r], out_fy[r]
            for i in range(fz.shape[0]):
                fx, fy = _combined_forces_v(c, fz[i], kappa[i], alpha[i], gamma[i], vx[i],
                                            False, v6)
                ox[i] = fx
                oy[i] = fy

    return combined_forces_loop


#: The compiled array loops, indexed by the version (False: MF 5.2, True: MF 6.x).
ARRAY_LOOPS = (_array_loop_of(False), _array_loop_of(True))
_RO1, _RO2 = "Array(f8, 1, 'C', readonly=True)", "Array(f8, 2, 'C', readonly=True)"
#: ... as called from Python (built ahead of time, :mod:`wheelslip.aot`)
_ARRAY_ENTRIES = ahead_versions(
    "forces", ARRAY_LOOPS, f"void({_RO2}, {', '.join([_RO1] * 5)}, f8[:, ::1], f8[:, ::1])")
#: :func:`apply_road_friction` and :func:`effective_rolling_radius` as called from Python
apply_road_friction_entry = ahead("apply_road_friction", apply_road_friction,
                                  f"void(f8[::1], {_RO1}, f8)")
effective_rolling_radius_entry = ahead("effective_rolling_radius", effective_rolling_radius,
                                       f"f8({_RO1}, f8, f8)")


def combined_forces_array(p, fz, kappa, alpha, gamma, vx, out_fx, out_fy):
    """Loop of :func:`combined_forces` over equal-length 1-D float64 arrays into ``out_fx``,
    ``out_fy`` (single thread, vectorised): the compiled loop of the version of ``p``
    (:data:`ARRAY_LOOPS`), the straight-line code of that version."""
    combined_forces_batch(p[None, :], fz, kappa, alpha, gamma, vx, out_fx[None, :],
                          out_fy[None, :])


def combined_forces_batch(ps, fz, kappa, alpha, gamma, vx, out_fx, out_fy):
    """:func:`combined_forces_array` of several tires of one version at once: ``ps`` (k, N)
    one packed parameter set a row, the points as there, ``out_fx`` and ``out_fy`` (k, n) one
    row a tire (C order). One compiled call instead of k: a fit's finite-difference Jacobian
    (:mod:`wheelslip.tire.fit`) is k near-equal tires on the same points. Row r equals
    :func:`combined_forces_array` of ``ps[r]`` bit for bit (the same loop)."""
    _ARRAY_ENTRIES[bool(ps[0, FITTYP] > MF6_FITTYP_MIN)](ps, fz, kappa, alpha, gamma, vx, out_fx,
                                                      out_fy)


#: The per-point functions :func:`point_loop` runs over arrays: name -> (inputs, outputs).
POINT_FUNCTIONS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "rolling_resistance_moment": (("fz", "fx", "vx", "gamma"), ("my",)),
    "peak_friction": (("fz", "gamma"), ("mux", "muy")),
    "slip_stiffnesses": (("fz", "gamma"), ("kx", "ky")),
    "relaxation_lengths": (("fz", "gamma"), ("sigma_kappa", "sigma_alpha")),
    "effective_rolling_radius": (("fz", "omega"), ("re",)),
}


def _point_loop_of(name: str, v6: bool):
    """The compiled loop of the scalar function ``name`` (:data:`POINT_FUNCTIONS`) for tire
    version ``v6``. ``name`` and ``v6`` are closure constants: numba prunes the other branches
    before typing, so only the function and version in use compile, each cached apart."""

    @njit(**_JIT)
    def point_loop(p, x0, x1, x2, x3, out0, out1):
        # one loop for all five functions (inputs x0.. and outputs out0.. by the table; unused
        # ones are any array): the scalar functions themselves, so the bits are theirs
        for i in range(x0.shape[0]):
            if name == "rolling_resistance_moment":
                out0[i] = rolling_resistance_moment_v(p, x0[i], x1[i], x2[i], x3[i], v6)
            elif name == "peak_friction":
                out0[i], out1[i] = peak_friction_v(p, x0[i], x1[i], v6)
            elif name == "slip_stiffnesses":
                out0[i], out1[i] = slip_stiffnesses_v(p, x0[i], fm.sin(x1[i]), v6)
            elif name == "relaxation_lengths":
                out0[i], out1[i] = relaxation_lengths_v(p, x0[i], fm.sin(x1[i]), v6)
            elif name == "effective_rolling_radius":
                out0[i] = effective_rolling_radius_v(p, x0[i], x1[i], v6)

    return point_loop


#: The point loops, by (name, version), as called from Python (built ahead of time)
_POINT_LOOPS = {
    (name, v6): ahead(f"point_{name}_{VERSIONS[v6]}", _point_loop_of(name, v6),
                      f"void({', '.join([_RO1] * 5)}, f8[::1], f8[::1])")
    for name in POINT_FUNCTIONS for v6 in (False, True)}


def point_loop(name: str, p: np.ndarray, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    """Evaluate the scalar function ``name`` (:data:`POINT_FUNCTIONS`, e.g.
    ``"peak_friction"``) of the tire ``p`` at every point of its input arrays (equal-length 1-D
    float64, C-contiguous, in the table's order and units), in one compiled loop of the version
    of ``p``; returns the output arrays, equal bit for bit to calling the function per point."""
    n_in, n_out = (len(x) for x in POINT_FUNCTIONS[name])
    if len(arrays) != n_in:
        raise TypeError(f"point_loop {name!r}: expected {n_in} input arrays, got {len(arrays)}")
    key = (name, bool(p[FITTYP] > MF6_FITTYP_MIN))
    loop = _POINT_LOOPS[key]
    outs = tuple(np.empty(arrays[0].shape) for _ in range(n_out))
    x = arrays + (arrays[0],) * (4 - n_in)
    loop(p, *x, outs[0], outs[-1])
    return outs


@njit(cache=True, error_model="numpy", parallel=True)
def combined_forces_array_parallel(p, fz, kappa, alpha, gamma, vx, out_fx, out_fy):
    """Multi-threaded variant of :func:`combined_forces_array` (numba prange)."""
    for i in prange(fz.shape[0]):
        fx, fy = _combined_forces(p, fz[i], kappa[i], alpha[i], gamma[i], vx[i], False)
        out_fx[i] = fx
        out_fy[i] = fy


def measure_evals_per_s(
    p: np.ndarray, n: int = 1_000_000, seed: int = 0, parallel: bool = False, repeats: int = 3
) -> float:
    """Combined Fx+Fy evaluations per second of :func:`combined_forces_array` (best of
    ``repeats``, after JIT warm-up) on a random grid: Fz 1-8 kN, |kappa| <= 0.3, |alpha| <= 0.2,
    gamma 0, vx 20 m/s. For benchmarks (``tire_evals_per_s``), not for tests."""
    import time

    rng = np.random.default_rng(seed)
    fz = rng.uniform(1000.0, 8000.0, n)
    kappa = rng.uniform(-0.3, 0.3, n)
    alpha = rng.uniform(-0.2, 0.2, n)
    gamma = np.zeros(n)
    vx = np.full(n, 20.0)
    ox = np.empty(n)
    oy = np.empty(n)
    fn = combined_forces_array_parallel if parallel else combined_forces_array
    fn(p, fz[:8], kappa[:8], alpha[:8], gamma[:8], vx[:8], ox[:8], oy[:8])
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(p, fz, kappa, alpha, gamma, vx, ox, oy)
        best = min(best, time.perf_counter() - t0)
    return n / best


def empty_packed() -> np.ndarray:
    """A packed array of the right length filled with NaN (for tests and builders)."""
    from .coefficients import N_COEF

    return np.full(N_COEF, np.nan)
