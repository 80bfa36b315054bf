"""Unit tests of the Python -> C translator on small functions: the C it writes, the C compiled
and run against Python (bit for bit in double), and one-line errors naming function and line."""

from __future__ import annotations

import ctypes
import math
import random
import subprocess
from dataclasses import dataclass, field

import pytest

from wheelslip.codegen.translate import Target, TranslationError, Translator

FLOAT_BUILD = False
LIMIT = 7  #: a module constant: written as a literal


@dataclass(slots=True)
class TParams:
    gain: float
    mode: int
    lo: float


@dataclass(slots=True)
class TState:
    x: float = 0.0
    n: int = 0
    on: bool = False
    buf: list[float] = field(default_factory=lambda: [0.0] * 3)


@dataclass(slots=True)
class TTop:
    t: TState = field(default_factory=TState)
    y: float = 0.0


def target(mode: int = 1) -> Target:
    return Target(
        states={TTop: "", TState: "t_"},
        params={(TParams, "gain"): "WSC_GAIN", (TParams, "lo"): "s->lo"},
        static={(TParams, "mode"): mode},
        preprocessor={"FLOAT_BUILD": "WHEELSLIP_FLOAT"},
        modules=(__name__, "wheelslip."),
    )


def c_of(func, mode: int = 1) -> str:
    tr = Translator(target(mode))
    tr.function(func)
    return tr.source()


# --- functions to translate ------------------------------------------------------------------
def helper(a: float, b: float) -> float:
    """A helper the step calls."""
    return a - (b - a) if a > b else b / 2


def step(state: TTop, u: float, w: list[float], p: TParams) -> float:
    """A step over a nested state: every construct of the subset once."""
    t = state.t
    acc = 0.0
    for k in range(3):  # sum of the inputs
        acc += w[k] * p.gain
    for j in range(2, 0, -1):
        t.buf[j] = t.buf[j - 1]
    t.buf[0] = u
    if p.mode == 1:
        t.x += p.gain * u - acc
    elif p.mode == 2:
        t.x -= u
    else:
        t.x = 0.0
    ok = p.lo <= u <= 10.0 and not t.on
    if t.n < LIMIT:
        t.n += 1
    t.on = ok or t.n >= LIMIT
    q = t.n / 2
    if FLOAT_BUILD:
        state.y = t.x
    else:
        state.y = t.x + 0.0
    unused = t.x * 2.0  # noqa: F841 - read nowhere: dropped from the C
    return helper(t.x, abs(u)) + q + math.sin(u) * (-1.5)


def test_the_c_follows_the_python():
    c = c_of(step)
    assert c.index("static ws_real helper(") < c.index("static ws_real step(")  # callee first
    assert "return a > b ? a - (b - a) : b / 2;" in c  # precedence kept, int literal stays int
    assert "for (k = 0; k < 3; ++k) {" in c and "for (j = 2; j > 0; --j) {" in c
    assert "s->t_buf[j] = s->t_buf[j - 1];" in c
    assert "s->t_x += WSC_GAIN * u - acc;" in c
    assert "s->t_x -= u" not in c and "s->t_x = WS_C(0.0)" not in c  # static mode 1 folded
    assert "ok = (s->lo <= u && u <= WS_C(10.0)) && !s->t_on;" in c  # chain -> &&, run-time lo
    assert "if (s->t_n < 7) {" in c  # module constant as a literal
    assert "q = (ws_real)s->t_n / 2;" in c  # int / int is a real division as in Python
    assert "#ifdef WHEELSLIP_FLOAT" in c and "#else" in c and "#endif" in c
    assert "unused" not in c
    assert "/* sum of the inputs */" in c
    assert "WS_SIN(u) * (-WS_C(1.5))" in c and "WS_FABS(u)" in c
    assert "static ws_real step(wheelslip_ctrl_state *s, ws_real u, const ws_real *w)" in c
    assert "t_x = WS_C(0.0)" in c_of(step, mode=3) and "t_x -= u" in c_of(step, mode=2)


HARNESS = """
#include <math.h>
#include <stdint.h>
typedef double ws_real;
#define WS_C(x) x
#define WS_FABS fabs
#define WS_SIN sin
#define WSC_GAIN 0.37
typedef struct { ws_real t_x; int32_t t_n; int32_t t_on; ws_real t_buf[3]; ws_real y;
                 ws_real lo; } wheelslip_ctrl_state;
%s
double run(wheelslip_ctrl_state *s, double u, const double *w) { return step(s, u, w); }
"""


class _CState(ctypes.Structure):
    _fields_ = [("t_x", ctypes.c_double), ("t_n", ctypes.c_int32), ("t_on", ctypes.c_int32),
                ("t_buf", ctypes.c_double * 3), ("y", ctypes.c_double), ("lo", ctypes.c_double)]


def test_compiled_translation_is_bit_identical_to_python(compiler, tmp_path):
    (tmp_path / "t.c").write_text(HARNESS % c_of(step))
    lib = tmp_path / "libt.so"
    subprocess.run([compiler, "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2",
                    "-ffp-contract=off", "-shared", "-fPIC", "-o", str(lib), str(tmp_path / "t.c"),
                    "-lm"], check=True)
    run = ctypes.CDLL(str(lib)).run
    run.restype = ctypes.c_double
    run.argtypes = [ctypes.POINTER(_CState), ctypes.c_double, ctypes.POINTER(ctypes.c_double)]
    p = TParams(gain=0.37, mode=1, lo=-2.0)
    py = TTop()
    cs = _CState(lo=p.lo)
    rng = random.Random(1)
    for _ in range(200):
        u = rng.uniform(-5.0, 12.0)
        w = [rng.uniform(-1.0, 1.0) for _ in range(3)]
        ref = step(py, u, w, p)
        out = run(ctypes.byref(cs), u, (ctypes.c_double * 3)(*w))
        assert out == ref
        assert (cs.t_x, cs.t_n, bool(cs.t_on), list(cs.t_buf), cs.y) == (
            py.t.x, py.t.n, py.t.on, py.t.buf, py.y)


# --- errors: one line, naming the function and its line ----------------------------------------
def bad_while(x: float) -> float:
    while x > 1.0:
        x -= 1.0
    return x


def bad_tuple(state: TState, x: float) -> None:
    state.x, state.n = x, 1


def bad_pow(x: float) -> float:
    return x**2


def bad_param_write(x: float, p: TParams) -> None:
    p.gain = x


def bad_type(x: float) -> int:
    n = 0
    n = x
    return n


def bad_unbound(x: float, p: TParams) -> float:
    return x * p.mode + p.nothing  # type: ignore[attr-defined]


def bad_annotation(x) -> float:  # noqa: ANN001
    return x


def bad_call(x: float) -> float:
    return max(x, 0.0)


def bad_recursion(x: float) -> float:
    return bad_recursion(x - 1.0) if x > 0.0 else x


def bad_keyword(x: float) -> float:
    return helper(a=x, b=x)


@pytest.mark.parametrize("func,message", [
    (bad_while, r"bad_while \(.*test_translate.py:\d+\): statement While is not in the C subset"),
    (bad_tuple, r"bad_tuple .*tuple assignment"),
    (bad_pow, r"bad_pow .*operator Pow"),
    (bad_param_write, r"parameters are read-only \(TParams.gain\)"),
    (bad_type, r"bad_type .*'n' is a int, assigned a real"),
    (bad_unbound, r"no C constant is bound to TParams.nothing"),
    (bad_annotation, r"parameter 'x' has no type annotation"),
    (bad_call, r"bad_call .*builtin max is not in the C subset"),
    (bad_recursion, r"recursion is not supported"),
    (bad_keyword, r"keyword arguments"),
])
def test_unsupported_python_is_a_clear_error(func, message):
    with pytest.raises(TranslationError, match=message) as err:
        c_of(func)
    assert "\n" not in str(err.value)


def test_the_error_names_the_source_line():
    with pytest.raises(TranslationError) as err:
        c_of(bad_while)
    import inspect

    line = inspect.getsourcelines(bad_while)[1] + 1  # the `while` is the line after the def
    assert f"test_translate.py:{line})" in str(err.value)


def test_math_constants_fold_to_exact_literals():
    def two_pi_wrap(ph: float) -> float:
        return ph - 2.0 * math.pi if ph >= 2.0 * math.pi else ph

    assert repr(2.0 * math.pi) in c_of(two_pi_wrap)


def bits(s: TTop, k: int) -> int:
    """Bit fields: C binds | and & below ==, Python above (the translation parenthesises)."""
    code = s.t.n | k
    if (code & 4) == 0 and code & 2 != 0:
        code = code | 8
    s.t.n = code
    buf = s.t.buf  # an alias of a state array
    buf[0] = buf[1] + 1.0
    return code & LIMIT


def test_bit_operators_and_array_aliases():
    c = c_of(bits)
    assert "code = s->t_n | k;" in c
    assert "if ((code & 4) == 0 && (code & 2) != 0) {" in c
    assert "s->t_buf[0] = s->t_buf[1] + WS_C(1.0);" in c
    assert "return code & 7;" in c
    s = TTop()
    s.t.n = 2
    assert bits(s, 1) == 3 and s.t.n == 11 and s.t.buf[0] == 1.0


def bad_bits(x: float) -> int:
    return x | 1  # type: ignore[operator]


def test_bit_operators_take_ints_only():
    with pytest.raises(TranslationError, match="ints only"):
        c_of(bad_bits)
