"""Hand-written elementary functions of the tire kernel against libm and a long-double reference."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from numba import njit

from wheelslip.tire import fastmath as fm
from wheelslip.tire import kernel as K

LONG = np.finfo(np.longdouble).nmant >= 63  # x87 80-bit long double (x86-64 Linux)


# not cached: numba's cache only tracks this file, so it would keep stale fastmath code
@njit(error_model="numpy")
def _apply(which, x, scalar):
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        v = x[i]
        if which == 0:
            out[i] = fm.atan_k(v, True) if scalar else fm.atan_k(v, False)
        elif which == 1:
            out[i] = fm.sin_k(v, True) if scalar else fm.sin_k(v, False)
        elif which == 2:
            out[i] = fm.cos_k(v, True) if scalar else fm.cos_k(v, False)
        elif which == 3:
            out[i] = fm.tan(v)
        else:
            out[i] = fm.exp_k(v, True) if scalar else fm.exp_k(v, False)
    return out


NAMES = ("atan", "sin", "cos", "tan", "exp")
NP = {"atan": np.arctan, "sin": np.sin, "cos": np.cos, "tan": np.tan, "exp": np.exp}
#: max error in ulp of the exact (long-double) value; measured 0.63, 0.80, 0.78, 0.97, 0.78
ULP_EXACT = {"atan": 1.0, "sin": 1.0, "cos": 1.0, "tan": 1.5, "exp": 1.0}


def fast(name, x, scalar=True):
    return _apply(NAMES.index(name), np.ascontiguousarray(x, dtype=float), scalar)


def _grid(name, n=200_000, seed=1):
    rng = np.random.default_rng(seed)
    if name == "atan":
        mag = np.exp(rng.uniform(-745.0, 709.0, n // 2))  # the whole double range
        dense = rng.uniform(-3.0, 3.0, n // 2)
        x = np.concatenate([mag * rng.choice([-1.0, 1.0], n // 2), dense])
        edges = [fm._T8, fm._T3P8, 1.0, 0.5]
        near = np.concatenate([np.nextafter(e, [-np.inf, np.inf]) for e in edges] + [edges])
        return np.concatenate([x, near, -near])
    if name == "exp":
        return np.concatenate([rng.uniform(-745.0, 709.7, n // 2), rng.uniform(-2.0, 2.0, n // 2)])
    # trigonometric: kernel range densely, then larger arguments up to TRIG_MAX, then values
    # next to multiples of pi/2 (the reduction's hard cases)
    k = np.arange(1, 20_001, dtype=float)
    near = (k * (math.pi / 2)).astype(float)
    near = np.concatenate([near, np.nextafter(near, np.inf), np.nextafter(near, -np.inf)])
    big = np.exp(rng.uniform(np.log(10.0), np.log(fm.TRIG_MAX), n // 4))
    x = np.concatenate([rng.uniform(-7.0, 7.0, n // 2), big, near])
    return np.concatenate([x, -x])


def _ulps(got, ref_ld):
    """|got - ref| in units of the last place of ref (computed in long double)."""
    ref = ref_ld.astype(float)
    ulp = np.spacing(np.abs(ref)).astype(np.longdouble)
    return np.asarray(np.abs(got.astype(np.longdouble) - ref_ld) / ulp, dtype=float)


@pytest.mark.skipif(not LONG, reason="needs an 80-bit long double reference")
@pytest.mark.parametrize("name", NAMES)
def test_error_against_exact_within_stated_ulps(name):
    x = _grid(name)
    got = fast(name, x)
    ref = NP[name](x.astype(np.longdouble))
    ok = ref != 0
    err = _ulps(got[ok], ref[ok])
    assert err.max() <= ULP_EXACT[name], (name, err.max(), x[ok][np.argmax(err)])


@pytest.mark.parametrize("name", NAMES)
def test_close_to_libm(name):
    # libm (math.*) is within ~0.5 ulp of exact, so fast and libm differ by < 1.5 (tan 2) ulp;
    # in relative terms <= 4e-16 (atan, sin, cos, exp) away from the zeros of sin, cos, tan
    x = _grid(name, n=40_000, seed=7)
    got = fast(name, x)
    f = getattr(math, name)
    ref = np.array([f(v) for v in x])
    ulp = np.spacing(np.abs(ref))
    d = np.abs(got - ref) / ulp
    assert d.max() <= (2.0 if name == "tan" else 1.5), (name, d.max(), x[np.argmax(d)])
    if name != "tan":
        big = np.abs(ref) > 1e-3
        rel = np.abs(got - ref)[big] / np.abs(ref[big])
        assert rel.max() <= 4e-16, (name, rel.max())


@pytest.mark.parametrize("name", ["atan", "sin", "cos", "exp"])
def test_branch_free_variant_is_bit_identical(name):
    # scalar=True takes a small-argument branch, scalar=False the branch-free code of the array
    # loop; the kernel relies on both giving the same bits
    x = np.concatenate([_grid(name, n=20_000, seed=3), [0.0, -0.0, 5e-324, -5e-324]])
    a, b = fast(name, x, True), fast(name, x, False)
    assert np.array_equal(a, b)
    assert np.array_equal(np.signbit(a), np.signbit(b))


def test_special_values():
    inf, nan = math.inf, math.nan
    atan = fast("atan", [0.0, -0.0, inf, -inf, nan, 1e308, -1e308, 5e-324, -5e-324])
    assert atan[0] == 0.0 and not np.signbit(atan[0]) and np.signbit(atan[1])
    assert atan[2] == math.pi / 2 and atan[3] == -math.pi / 2 and math.isnan(atan[4])
    assert atan[5] == math.pi / 2 and atan[6] == -math.pi / 2
    assert atan[7] == 5e-324 and atan[8] == -5e-324
    for name in ("sin", "tan"):
        v = fast(name, [0.0, -0.0, 5e-324, -5e-324, 1e-300])
        assert list(v) == [0.0, 0.0, 5e-324, -5e-324, 1e-300] and np.signbit(v[1])
    assert list(fast("cos", [0.0, -0.0, 5e-324])) == [1.0, 1.0, 1.0]
    # beyond the exact-reduction bound (and inf, nan) the trig functions give NaN
    for name in ("sin", "cos", "tan"):
        v = fast(name, [inf, -inf, nan, 2.0 * fm.TRIG_MAX, -1e300])
        assert np.all(np.isnan(v)), name
        assert np.isfinite(fast(name, [fm.TRIG_MAX, -fm.TRIG_MAX])).all()


def test_exp_overflow_underflow_and_subnormals():
    x = np.array([math.inf, -math.inf, math.nan, 709.78, 709.79, 1e300, -1e300, 0.0, -0.0])
    v = fast("exp", x)
    assert v[0] == math.inf and v[1] == 0.0 and math.isnan(v[2])
    assert v[3] == pytest.approx(math.exp(709.78), rel=4e-16) and v[4] == math.inf
    assert v[5] == math.inf and v[6] == 0.0 and v[7] == 1.0 and v[8] == 1.0
    # gradual underflow: subnormal results within one subnormal step of libm's
    xs = np.linspace(-745.2, -708.0, 5001)
    got = fast("exp", xs)
    ref = np.array([math.exp(t) for t in xs])
    assert np.all(np.abs(got - ref) <= np.maximum(np.spacing(ref), 5e-324))
    assert fast("exp", [-745.2])[0] == 0.0 and fast("exp", [-745.1])[0] == 5e-324


def test_no_fastmath_flags_in_the_kernel():
    # reassociation would cancel the error-free transformations (two-sum terms) silently;
    # cos next to pi/2 exercises them (value 6.1e-17, needs the reduction's low parts)
    fns = [fm.atan_k, fm.sin_k, fm.cos_k, fm.tan, fm.exp_k, K._mf, K.combined_forces,
           *K.ARRAY_LOOPS, K.low_speed_forces, K.relaxation_lengths]
    for f in fns:
        assert not f.targetoptions.get("fastmath"), f
        assert type(f._cache).__name__ != "NullCache", f  # cache=True
    x = np.array([math.pi / 2, -math.pi / 2, 3 * math.pi / 2, 1e6 * math.pi / 2])
    got = fast("cos", x)
    ref = np.array([math.cos(v) for v in x])
    assert np.all(np.abs(got - ref) <= 1.5 * np.spacing(np.abs(ref)))


def test_coefficients_reproduce():
    pytest.importorskip("mpmath")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        c = fm._derive_coefficients()
    assert tuple(c["atan"]) == fm._AT and tuple(c["sin"]) == fm._S
    assert tuple(c["cos"]) == fm._C and tuple(c["exp"]) == fm._E
