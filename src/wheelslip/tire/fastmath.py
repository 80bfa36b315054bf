"""Hand-written elementary functions (atan, sin, cos, tan, exp) for the numba tire kernel.

Why hand-written: numba turns ``math.atan``/``math.tan`` into calls to the C library and
``math.sin``/``cos``/``exp`` into LLVM intrinsics that also end as libm calls. The llvmlite of this
environment is not SVML-patched (``numba -s``: "SVML Operational: False"), so LLVM has no vector
versions of them: every Magic-Formula evaluation made ~15 opaque calls of ~15 ns each and the
array loop could not be vectorised. No maintained library provides numba-inlinable versions, so
these are written here from the textbook recipes (Cody-Waite argument reduction as in Cephes /
fdlibm, a polynomial on the reduced interval, error-free transformations (two-sum, FMA) where
the last bit matters). They are plain arithmetic that LLVM inlines (``forceinline``: LLVM's
alwaysinline; numba's own ``inline="always"`` made the kernel compile for minutes) and
vectorises (AVX2 here) in loops.

Method (coefficients: Chebyshev interpolants of the reduced functions, computed in 50-digit
arithmetic with mpmath by :func:`_derive_coefficients`, rounded to double; polynomials evaluated
with FMA in Estrin's scheme for a short dependency chain):

* ``atan``: Cephes' three ranges, ``|x| <= tan(pi/8)``: ``x``; ``<= tan(3pi/8)``:
  ``pi/4 + atan((|x|-1)/(|x|+1))``; else ``pi/2 + atan(-1/|x|)`` (one division for all three,
  its rounding error and that of ``|x| +- 1`` carried as a first-order correction), then
  ``atan(t) = t + t z P(z)``, ``z = t^2 <= tan(pi/8)^2``, P of degree 10, and the sign of x.
* ``sin``, ``cos``, ``tan``: ``j = round(x 2/pi)``, ``r = x - j pi/2`` with pi/2 in three
  parts (``x - j HI`` exact by FMA, the rest by an exact product and two-sum) carried as
  ``hi + lo``, ``|r| <= pi/4``; ``sin r = r + r z S(z)`` (S degree 5), ``cos r = 1 - z/2 +
  z^2 C(z)`` (C degree 5, with the rounding errors of ``z`` and ``1 - z/2``), quadrant by
  ``j mod 4``; ``tan = sin r / cos r`` or ``-cos r / sin r`` from the unrounded sums, one
  division and one Newton correction.
* ``exp``: ``n = round(x / ln 2)``, ``r = x - n ln2`` (ln 2 in two parts), ``|r| <= ln2/2``,
  ``exp r = 1 + r + r^2 E(r)`` (E degree 10, ``1 + r`` by two-sum), times ``2^n`` built from
  the exponent bits in two factors (subnormal results round once).

Branches: :func:`atan_k`, :func:`sin_k`, :func:`cos_k`, :func:`exp_k` take a constant flag
``scalar``. True: a small-argument fast path (``|x| <= tan(pi/8)``, ``pi/4``, ``ln2/2``: no
reduction or scaling, one polynomial) taken as a branch, for the scalar plant; False: everything
as selects, which LLVM's cost model vectorises in the array loop. Both give the same bits
(tested). :func:`atan`, :func:`sin`, :func:`cos`, :func:`exp` are the scalar versions.

Accuracy (``tests/tire/test_fastmath.py``, against a long-double reference on 2e5-4e5 points
per function, including the whole double range for atan and exp, ``|x|`` up to ``2^26`` and the
neighbours of ``k pi/2`` for the trigonometric ones): max error 0.65 ulp (atan), 0.80 (sin),
0.81 (cos), 0.95 (tan), 0.77 (exp); libm is 0.50-0.53 there, and the two differ by at most 1
ulp. Special values: NaN in gives NaN; ``atan(+-inf) = +-pi/2``; ``exp(inf) = inf``,
``exp(-inf) = 0``, overflow to inf above ~709.78, gradual underflow to 0 below ~-745.13;
``sin``/``cos``/``tan`` of +-inf and of ``|x| > TRIG_MAX = 2^26`` (beyond which this reduction
is no longer exact; the tire kernel only sees a few radians) return NaN, like Cephes'
total-loss threshold; signed zeros are preserved by atan, sin, tan.

No ``fastmath`` flags: the evaluation order written here is the one executed (IEEE semantics;
reassociation would cancel the two-sum terms). ``_fma`` is ``llvm.fma``: one correctly rounded
instruction on CPUs with FMA (exact, but a slow library call, on CPUs without).
``error_model="numpy"``: no Python zero-division checks, which would block vectorisation.

Numba's on-disk cache tracks only the source file of the cached function; :mod:`wheelslip.jit_cache`
adds the package modules it imports, so editing this file recompiles ``kernel.py`` and
``vehicle/dynamics.py`` (and everything above them) on the next run.
"""

from __future__ import annotations

import math
from typing import Any

from .. import jit_cache
from ..jit import imported, intrinsic, njit

ir, types = imported("llvmlite.ir"), imported("numba.core.types")  # for the intrinsics

_JIT: dict[str, Any] = {"cache": True, "error_model": "numpy", "forceinline": True}
#: helpers only compiled code calls (no wrappers, :data:`wheelslip.jit_cache.INNER`)
_JIT_INNER: dict[str, Any] = {**_JIT, **jit_cache.INNER}

# ---- constants (hex literals: exact doubles)
_T8 = float.fromhex("0x1.a827999fcef32p-2")  # tan(pi/8)
_T3P8 = float.fromhex("0x1.3504f333f9de6p+1")  # tan(3 pi/8)
_PIO2_HI = float.fromhex("0x1.921fb54442d18p+0")  # pi/2 rounded
_PIO2_LO = float.fromhex("0x1.1a62633145c07p-54")  # pi/2 - _PIO2_HI
_PIO4_HI = float.fromhex("0x1.921fb54442d18p-1")
_PIO4_LO = float.fromhex("0x1.1a62633145c07p-55")
_TWO_OVER_PI = float.fromhex("0x1.45f306dc9c883p-1")
_PIO2_LO2 = float.fromhex("-0x1.f1976b7ed8fbcp-110")  # pi/2 - _PIO2_HI - _PIO2_LO
#: Adding 1.5 * 2^52 rounds a double of magnitude < 2^51 to an integer (round to nearest even);
#: the integer is then in the low bits of the sum's representation.
_RND = 6755399441055744.0
#: sin/cos/tan return NaN for |x| above this (argument reduction exact only below).
TRIG_MAX = 2.0**26
_LOG2E = float.fromhex("0x1.71547652b82fep+0")
_LN2_HI = float.fromhex("0x1.62e42fefa3800p-1")  # 42 bits: n * _LN2_HI exact for |n| < 2^11
_LN2_LO = float.fromhex("0x1.ef35793c76730p-45")
_HALF_LN2 = 0.34657359027997264  # below ln(2)/2: round(x / ln 2) = 0

# atan(t) = t + t z P(z), z = t^2 in [0, tan(pi/8)^2]; P ascending
_AT = (
    -0.3333333333333333,
    0.19999999999995516,
    -0.14285714284665682,
    0.11111111015187018,
    -0.0909090457530649,
    0.07692183125376892,
    -0.06664510525508936,
    0.05858140904866328,
    -0.050854078345894844,
    0.03923044778479309,
    -0.019175404711104935,
)
# sin(r) = r + r z S(z), z = r^2 in [0, (pi/4)^2]
_S = (
    -0.16666666666666666,
    0.008333333333330948,
    -0.00019841269836756774,
    2.7557316101617874e-06,
    -2.505113165023518e-08,
    1.5918115263265974e-10,
)
# cos(r) = 1 - z/2 + z^2 C(z)
_C = (
    0.041666666666666664,
    -0.0013888888888887398,
    2.480158729876456e-05,
    -2.7557317271145144e-07,
    2.087614614655861e-09,
    -1.1382623647474604e-11,
)
# exp(r) = 1 + r + r^2 E(r), r in [-ln2/2, ln2/2]
_E = (
    0.5,
    0.1666666666666667,
    0.04166666666666667,
    0.008333333333326136,
    0.0013888888888883748,
    0.00019841269874820627,
    2.4801587325547743e-05,
    2.7557255400206422e-06,
    2.75572736431103e-07,
    2.5105217004720745e-08,
    2.0914686968086876e-09,
)
_AT0, _AT1, _AT2, _AT3, _AT4, _AT5, _AT6, _AT7, _AT8, _AT9, _AT10 = _AT
_S0, _S1, _S2, _S3, _S4, _S5 = _S
_C0, _C1, _C2, _C3, _C4, _C5 = _C
_E0, _E1, _E2, _E3, _E4, _E5, _E6, _E7, _E8, _E9, _E10 = _E


@intrinsic
def _bits_to_f64(typingctx, i):
    """Reinterpret the bits of an int64 as a float64 (LLVM bitcast; vectorisable)."""
    if i != types.int64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@intrinsic
def _f64_to_bits(typingctx, x):
    """The bits of a float64 as an int64 (LLVM bitcast; vectorisable)."""
    if x != types.float64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


_RND_BITS = 0x4338000000000000  # bits of _RND


@intrinsic
def _fma(typingctx, a, b, c):
    """Fused multiply-add ``a*b + c`` with one rounding (IEEE fma, ``llvm.fma``; one
    instruction on CPUs with FMA, exact either way)."""
    if not (a == types.float64 and b == types.float64 and c == types.float64):
        return None

    def codegen(context, builder, signature, args):
        return builder.fma(args[0], args[1], args[2])

    return types.float64(types.float64, types.float64, types.float64), codegen


@njit(**_JIT_INNER)
def _pow2(n):
    """2.0**n for an integer n in [-1022, 1023] (int64)."""
    return _bits_to_f64((n + 1023) << 52)


@njit(**_JIT_INNER)
def _fast_two_sum(a, b):
    """(s, e) with s = fl(a + b) and s + e = a + b exactly, for |a| >= |b| (Dekker)."""
    s = a + b
    return s, b - (s - a)


@njit(**_JIT_INNER)
def _atan_p(z):
    """P(z) of atan(t) = t + t z P(z), Estrin's scheme (short dependency chain)."""
    z2 = z * z
    z4 = z2 * z2
    return _fma(
        z4 * z4,
        _fma(z2, _AT10, _fma(z, _AT9, _AT8)),
        _fma(
            z4,
            _fma(z2, _fma(z, _AT7, _AT6), _fma(z, _AT5, _AT4)),
            _fma(z2, _fma(z, _AT3, _AT2), _fma(z, _AT1, _AT0)),
        ),
    )


@njit(**_JIT)
def atan_k(x, scalar):
    """Arc tangent (rad) of a float64; < 1 ulp (see module docstring). ``scalar`` (a constant
    at the call site): True takes the small-argument fast path as a branch (scalar code);
    False is branch-free (LLVM's cost model then vectorises loops over it). Same value."""
    ax = abs(x)
    if scalar and ax <= _T8:
        # fast path, same value as the general one (hi = lo = corr = 0, t = ax); a branch for
        # scalar code, if-converted (both paths, blended) in vectorised loops
        z = ax * ax
        return math.copysign(ax + _fma(ax * z, _atan_p(z), 0.0), x)
    ax = abs(x)
    big = ax > _T3P8
    mid = ax > _T8
    # t = (num + num_lo)/(den + den_lo): -1/ax, (ax - 1)/(ax + 1) or ax/1
    nm, nm_lo = _fast_two_sum(-1.0, ax)
    dm, dm_lo = _fast_two_sum(1.0, ax)
    num = -1.0 if big else (nm if mid else ax)
    num_lo = nm_lo if (mid and not big) else 0.0
    den = ax if big else (dm if mid else 1.0)
    den_lo = dm_lo if (mid and not big) else 0.0
    hi = _PIO2_HI if big else (_PIO4_HI if mid else 0.0)
    lo = _PIO2_LO if big else (_PIO4_LO if mid else 0.0)
    t = num / den
    # t + corr = (num + num_lo)/(den + den_lo) (off the critical path)
    corr = (_fma(-t, den, num) + (num_lo - t * den_lo)) / den
    corr = corr if ax != math.inf else 0.0
    z = t * t
    p = _atan_p(z)
    # atan(t + corr) = atan(t) + corr/(1 + t^2); hi + t summed exactly
    s, e = _fast_two_sum(hi, t)
    y = s + _fma(t * z, p, (lo + e) + _fma(-corr, z, corr))
    return math.copysign(y, x)


@njit(**_JIT_INNER)
def _sincos(x):
    """sin and cos of r = x - j pi/2 (|r| <= pi/4) as unevaluated sums ``sh + sl``,
    ``ch + cl`` (extra precision for tan), and the quadrant j (int64). The reduction is carried
    as hi + lo so that it adds no rounding error. j = 0 for |x| > TRIG_MAX or NaN (the callers
    return NaN there)."""
    ok = abs(x) <= TRIG_MAX
    xs = x if ok else 0.0
    tr = _fma(xs, _TWO_OVER_PI, _RND)
    jf = tr - _RND  # round(x 2/pi)
    a = _fma(-jf, _PIO2_HI, xs)  # exact: a multiple of 2^-53 below 1 in magnitude
    # hi + lo = a - j (LO + LO2): exact product j LO = p + p_lo, two-sum of a - p
    p = jf * _PIO2_LO
    p_lo = _fma(jf, _PIO2_LO, -p)
    hi = a - p
    bv = hi - a
    e = (a - (hi - bv)) - (p + bv)
    lo = _fma(-jf, _PIO2_LO2, e - p_lo)
    sl = _sin_tail(hi, lo)
    w, cl = _cos_tail(hi, lo)
    return hi, sl, w, cl, _f64_to_bits(tr) - _RND_BITS


@njit(**_JIT_INNER)
def _sin_tail(hi, lo):
    """sl with sin(hi + lo) ~ hi + sl, |hi| <= pi/4, |lo| <= ulp(hi)."""
    z = hi * hi
    z2 = z * z
    s = _fma(z2 * z2, _fma(z, _S5, _S4), _fma(z2, _fma(z, _S3, _S2), _fma(z, _S1, _S0)))
    return _fma(hi * z, s, lo * (1.0 - 0.5 * z))  # + lo cos(hi)


@njit(**_JIT_INNER)
def _cos_tail(hi, lo):
    """(w, cl) with cos(hi + lo) ~ w + cl, |hi| <= pi/4, |lo| <= ulp(hi)."""
    z = hi * hi
    z_lo = _fma(hi, hi, -z)
    z2 = z * z
    c = _fma(z2 * z2, _fma(z, _C5, _C4), _fma(z2, _fma(z, _C3, _C2), _fma(z, _C1, _C0)))
    hz = 0.5 * z
    w = 1.0 - hz
    return w, _fma(z2, c, (((1.0 - w) - hz) - 0.5 * z_lo) - lo * hi)  # - lo sin(hi)


@njit(**_JIT)
def sin_k(x, scalar):
    """Sine of a float64 (rad); < 1 ulp for |x| <= TRIG_MAX, NaN beyond. ``scalar``: as in
    :func:`atan_k` (fast path for |x| <= pi/4, same value)."""
    if scalar and abs(x) <= _PIO4_HI:  # fast path: no reduction (j = 0, lo = 0), one polynomial
        v = x + _sin_tail(x, 0.0)
        return x if x == 0.0 else v
    sh, sl, ch, cl, j = _sincos(x)
    odd = (j & 1) != 0
    v = (ch + cl) if odd else (sh + sl)
    v = -v if (j & 2) != 0 else v
    v = x if x == 0.0 else v  # keeps the sign of zero
    return v if abs(x) <= TRIG_MAX else math.nan


@njit(**_JIT)
def cos_k(x, scalar):
    """Cosine of a float64 (rad); < 1 ulp for |x| <= TRIG_MAX, NaN beyond. ``scalar``: as in
    :func:`atan_k` (fast path for |x| <= pi/4, same value)."""
    if scalar and abs(x) <= _PIO4_HI:  # fast path: no reduction (j = 0, lo = 0), one polynomial
        w, cl = _cos_tail(x, 0.0)
        return w + cl
    sh, sl, ch, cl, j = _sincos(x)
    odd = (j & 1) != 0
    v = (sh + sl) if odd else (ch + cl)
    v = -v if ((j + 1) & 2) != 0 else v
    return v if abs(x) <= TRIG_MAX else math.nan


@njit(**_JIT)
def atan(x):
    """Arc tangent (rad), :func:`atan_k` with the scalar fast path."""
    return atan_k(x, True)


@njit(**_JIT)
def sin(x):
    """Sine (rad), :func:`sin_k` with the scalar fast path."""
    return sin_k(x, True)


@njit(**_JIT)
def cos(x):
    """Cosine (rad), :func:`cos_k` with the scalar fast path."""
    return cos_k(x, True)


@njit(**_JIT)
def tan(x):
    """Tangent of a float64 (rad); ~1 ulp for |x| <= TRIG_MAX, NaN beyond."""
    sh, sl, ch, cl, j = _sincos(x)
    odd = (j & 1) != 0
    nh = -ch if odd else sh
    nl = -cl if odd else sl
    dh = sh if odd else ch
    dl = sl if odd else cl
    inv = 1.0 / (dh + dl)
    q = (nh + nl) * inv
    # (nh + nl)/(dh + dl) = q + (nh - q dh + nl - q dl)/(dh + dl): one Newton correction
    v = _fma(_fma(-q, dh, nh) + (nl - q * dl), inv, q)
    v = x if x == 0.0 else v
    return v if abs(x) <= TRIG_MAX else math.nan


@njit(**_JIT_INNER)
def _exp_poly(r):
    """exp(r) for |r| <= ln2/2 (E by Estrin, 1 + r by two-sum)."""
    r2 = r * r
    r4 = r2 * r2
    e = _fma(
        r4 * r4,
        _fma(r2, _E10, _fma(r, _E9, _E8)),
        _fma(
            r4,
            _fma(r2, _fma(r, _E7, _E6), _fma(r, _E5, _E4)),
            _fma(r2, _fma(r, _E3, _E2), _fma(r, _E1, _E0)),
        ),
    )
    s, err = _fast_two_sum(1.0, r)
    return s + _fma(r2, e, err)


@njit(**_JIT)
def exp_k(x, scalar):
    """Exponential of a float64; < 1 ulp, inf above ~709.78, 0 below ~-745.13. ``scalar``: as
    in :func:`atan_k` (fast path for |x| <= ln2/2, no scaling, same value)."""
    if scalar and abs(x) <= _HALF_LN2:
        return _exp_poly(x)
    xc = 710.0 if x > 710.0 else x
    xc = -746.0 if xc < -746.0 else xc
    xc = 0.0 if x != x else xc
    tr = _fma(xc, _LOG2E, _RND)
    nf = tr - _RND  # round(x / ln 2)
    r = _fma(-nf, _LN2_LO, _fma(-nf, _LN2_HI, xc))
    y = _exp_poly(r)
    n = _f64_to_bits(tr) - _RND_BITS
    n1 = n >> 1
    y = (y * _pow2(n1)) * _pow2(n - n1)
    return x if x != x else y


@njit(**_JIT)
def exp(x):
    """Exponential, :func:`exp_k` with the scalar fast path."""
    return exp_k(x, True)


def _derive_coefficients() -> dict[str, list[float]]:
    """Recompute the polynomial coefficients above (needs mpmath; development aid, not used at
    run time): Chebyshev interpolants of the reduced functions on the reduced intervals."""
    import mpmath as mp

    mp.mp.dps = 50

    def fit(g, a, b, deg):
        c = mp.chebyfit(g, [a, b], deg + 1)
        return [float(ci) for ci in c[::-1]]

    def g_atan(z):
        if z == 0:
            return mp.mpf(-1) / 3
        t = mp.sqrt(z)
        return (mp.atan(t) / t - 1) / z

    def g_sin(z):
        if z == 0:
            return mp.mpf(-1) / 6
        r = mp.sqrt(z)
        return (mp.sin(r) / r - 1) / z

    def g_cos(z):
        if z == 0:
            return mp.mpf(1) / 24
        return (mp.cos(mp.sqrt(z)) - 1 + z / 2) / z**2

    def g_exp(r):
        if r == 0:
            return mp.mpf(1) / 2
        return (mp.exp(r) - 1 - r) / r**2

    q2 = mp.mpf(math.pi / 4) ** 2 * 1.0001
    h = mp.mpf(math.log(2) / 2) * 1.0001
    return {
        "atan": fit(g_atan, 0, mp.mpf(_T8) ** 2 * 1.0001, 10),
        "sin": fit(g_sin, 0, q2, 5),
        "cos": fit(g_cos, 0, q2, 5),
        "exp": fit(g_exp, -h, h, 10),
    }
