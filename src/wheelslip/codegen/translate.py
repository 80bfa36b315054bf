"""Translate the controller's Python step functions into C99: the maths is written once, in
:mod:`wheelslip.control`, and the exported C is generated from it.

Why a hand translator: the step functions are scalar float code over slot dataclasses, and the C
must be readable ECU code over one caller-owned struct (``s->esc_phase``), with the parameters as
``#define`` constants, the same operation order (the double build is bit-identical to Python) and
no runtime. Cython, mypyc, Nuitka or numba produce C that links against the Python runtime or
LLVM; Pythran and Shed Skin emit C++ templates; none maps dataclass attributes onto struct fields
and parameters onto named constants. The subset below is small enough to translate directly with
:mod:`ast`, and a construct outside it is a :class:`TranslationError` naming the function, file and
line (so a change to the maths that the C cannot follow fails the export, not the car).

The subset
----------
* Functions with annotated parameters: ``float``/``int``/``bool`` scalars, ``list[float]`` /
  ``tuple[float, ...]`` arrays (``const ws_real *``), state dataclasses (all views into the one
  ``wheelslip_ctrl_state *s``: ``state.esc.phase`` is ``s->esc_phase``) and parameter dataclasses
  (never passed: ``p.b0`` is the constant bound to ``ESCParams.b0``, e.g. ``WSC_ESC_B0``). The
  return type is a scalar or None.
* Statements: one-target assignment and augmented assignment (``+= -= *= /=``) to locals, state
  fields and array elements; ``if``/``elif``/``else``; ``for i in range(...)`` with a constant step;
  ``return``; ``pass``; a call as a statement; local aliases of a state or parameter block
  (``sup = state.sup``) or of a state array (``wv = state.diag.w``). Locals are declared at
  the top of the C function with the type of their first assignment.
* Expressions: float/int/bool literals, ``+ - * /`` (an int / int is a real division), ``| &``
  of ints (bit fields), unary ``-``/``not``, comparisons (chains become ``&&``), ``and``/``or``,
  ``x if c else y``, module constants (folded to literals, or the C name the target maps them
  to), ``math.pi``, ``math.sin``, ``math.isfinite``, ``abs`` and calls of other functions in the
  subset (translated too, callees first).
* Folded at generation time: conditions over the parameters the target declares static (which
  estimator, MPC or PID), so each controller's C holds only its own blocks; ``if FLOAT_BUILD:``
  (a module constant, False in Python) becomes ``#ifdef WHEELSLIP_FLOAT``: the float build's own
  rounding rule, written next to the double one.
"""

from __future__ import annotations

import ast
import builtins
import functools
import inspect
import io
import math
import re
import textwrap
import tokenize
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any

from ..errors import CodegenError

REAL, INT, BOOL, VOID = "real", "int", "bool", "void"
C_TYPES = {REAL: "ws_real", INT: "int", BOOL: "int", VOID: "void"}
#: C precedence levels (higher binds tighter)
_TERN, _OR, _AND, _BITOR, _BITAND, _EQ, _REL, _ADD, _MUL = 3, 4, 5, 6, 8, 9, 10, 12, 13
_UNARY, _POSTFIX, _PRIM = 14, 15, 16
_C_RESERVED = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while s in out".split()
)
_NO_STATIC = object()


class TranslationError(CodegenError):
    """Python the C translator does not support (the message names function, file and line)."""


def c_real(value: float) -> str:
    """A ``ws_real`` literal with the exact double value: ``WS_C(0.33)``, ``(-WS_C(400.0))``."""
    v = float(value)
    if not math.isfinite(v):
        raise CodegenError(f"C literal: expected a finite value, got {v!r}")
    text = repr(abs(v))
    return f"(-WS_C({text}))" if math.copysign(1.0, v) < 0 else f"WS_C({text})"


@dataclass(frozen=True)
class StateRef:
    """A state dataclass: its fields are ``s->{prefix}{name}``."""

    cls: type
    prefix: str


@dataclass(frozen=True)
class ParamsRef:
    """A parameter dataclass: its fields are bound constants (or run-time fields of ``s``)."""

    cls: type


@dataclass(frozen=True)
class Array:
    """A real array (``const ws_real *`` parameter or a state array field)."""

    elem: str = REAL


@dataclass
class Target:
    """What the translator needs to know about the data of one export.

    states: state dataclass -> prefix of its fields in ``wheelslip_ctrl_state``;
    params: ``(parameter class, field)`` -> C expression (a ``#define`` or ``s->`` run-time field);
    static: ``(parameter class, field)`` -> value folded at generation time;
    names: module constant -> C identifier (else its value is written as a literal);
    preprocessor: module bool constant -> macro, ``if NAME:`` becomes ``#ifdef MACRO``;
    modules: prefixes of the modules whose functions may be called (and are translated too);
    params_in_state: the ``WSC_`` constants read ``s`` (the run-time-parameter build, where
    they are fields of ``s->prm``), so a function that reads one takes ``s``.
    """

    states: dict[type, str]
    params: dict[tuple[type, str], str]
    static: dict[tuple[type, str], Any] = field(default_factory=dict)
    names: dict[str, str] = field(default_factory=dict)
    preprocessor: dict[str, str] = field(default_factory=dict)
    modules: tuple[str, ...] = ("wheelslip.",)
    params_in_state: bool = False


@dataclass
class _Ex:
    code: str
    prec: int
    type: Any  # REAL, INT, BOOL, VOID or Array
    static: Any = _NO_STATIC


@dataclass
class CFunction:
    """One translated function: its C name, signature pieces and text."""

    name: str
    needs_s: bool
    params: list[tuple[str, Any]]  # (python name, type or StateRef/ParamsRef)
    ret: str
    text: str


@functools.cache
def _resolved_hints(obj: Any) -> Mapping[str, Any]:
    """``typing.get_type_hints(obj)``, once per class or function: it evaluates every string
    annotation again on each call (the package's modules postpone their annotations), and a
    library's translation asks it thousands of times (2346 calls, 1.3 s of the 1.8 s of one
    mpc-esc library and export, before this cache). Read-only: every caller shares it."""
    return types.MappingProxyType(typing.get_type_hints(obj))


def _hints(obj: Any, where: str) -> Mapping[str, Any]:
    try:
        return _resolved_hints(obj)
    except Exception as err:  # a NameError of a string annotation, typically
        raise TranslationError(f"{where}: cannot resolve the annotations ({err})") from None


def _strip_optional(t: Any) -> Any:
    if isinstance(t, types.UnionType) or typing.get_origin(t) is typing.Union:
        args = [a for a in typing.get_args(t) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return t


class Translator:
    """Translates functions (and, first, the functions they call) into C; :meth:`source` is the
    C text of everything translated so far, callees before callers."""

    def __init__(self, target: Target) -> None:
        self.target = target
        self.done: dict[Any, CFunction] = {}
        self._busy: set[Any] = set()
        self.order: list[CFunction] = []

    def function(self, func: Any) -> CFunction:
        if func in self.done:
            return self.done[func]
        if func in self._busy:
            raise TranslationError(f"{func.__qualname__}: recursion is not supported in the C")
        self._busy.add(func)
        try:
            fn = _Function(self, func).translate()
        finally:
            self._busy.discard(func)
        self.done[func] = fn
        self.order.append(fn)
        return fn

    def source(self) -> str:
        return "\n".join(fn.text for fn in self.order)

    # --- types -------------------------------------------------------------------------------
    def kind(self, t: Any, where: str) -> Any:
        """The translator's type of a Python annotation."""
        t = _strip_optional(t)
        if t is float:
            return REAL
        if t is bool:
            return BOOL
        if t is int:
            return INT
        if t is None or t is type(None):
            return VOID
        if isinstance(t, type) and t in self.target.states:
            return StateRef(t, self.target.states[t])
        if isinstance(t, type) and is_dataclass(t) and t.__name__.endswith("Params"):
            return ParamsRef(t)
        origin = typing.get_origin(t)
        if origin in (list, tuple) and all(a in (float, Ellipsis) for a in typing.get_args(t)):
            return Array(REAL)
        raise TranslationError(f"{where}: type {t!r} is not in the C subset")


@functools.cache
def _source(func: Any) -> tuple[ast.stmt, int, str, Mapping[int, str]]:
    """``func``'s parsed source (its first statement: the definition), its first line in its
    file, the file, and its comments by line (linter notes left out), read once per function:
    finding a function's source tokenizes its file's text from the function on
    (``inspect.getsourcelines``), a third of a library's generation when every generation read
    every function again. The tree is shared: the translator only reads it."""
    lines, first = inspect.getsourcelines(func)
    file = inspect.getsourcefile(func) or "?"
    src = textwrap.dedent("".join(lines))
    tree = ast.parse(src).body[0]
    comments: dict[int, str] = {}
    try:
        for tok in tokenize.generate_tokens(io.StringIO(src).readline):
            if tok.type == tokenize.COMMENT:
                text = tok.string.lstrip("#").strip().replace("*/", "* /")
                if text and not text.startswith(("fmt:", "noqa", "type:")):  # linter notes
                    comments[tok.start[0]] = text
    except tokenize.TokenError:  # pragma: no cover - a source that does not parse fails later
        pass
    return tree, first, file, types.MappingProxyType(comments)


class _Function:
    def __init__(self, tr: Translator, func: Any) -> None:
        self.tr = tr
        self.func = func
        self.name = func.__qualname__
        try:
            tree, first, self.file, comments = _source(func)
        except (OSError, TypeError) as err:
            raise TranslationError(f"{self.name}: no Python source to translate ({err})") from None
        self.offset = first - 1
        if not isinstance(tree, ast.FunctionDef):
            raise TranslationError(f"{self.name}: expected a function definition")
        self.tree: ast.FunctionDef = tree
        self.comments: dict[int, str] = dict(comments)
        self.globals = func.__globals__
        self.locals: dict[str, Any] = {}  # python name -> type
        self.cnames: dict[str, str] = {}
        self.aliases: dict[str, Any] = {}
        self.args: dict[str, Any] = {}
        self.needs_s = False
        self.reads: set[str] = set()
        self.lines: list[str] = []
        self.cursor = 0
        self.ret: Any = VOID

    # --- errors ------------------------------------------------------------------------------
    def error(self, node: ast.AST | None, msg: str) -> TranslationError:
        line = self.offset + getattr(node, "lineno", 1)
        return TranslationError(f"{self.name} ({self.file}:{line}): {msg}")

    # --- driver ------------------------------------------------------------------------------
    def translate(self) -> CFunction:
        fd = self.tree
        a = fd.args
        if a.vararg or a.kwarg or a.kwonlyargs or a.posonlyargs or a.defaults or fd.decorator_list:
            raise self.error(fd, "only plain positional parameters without defaults or "
                                 "decorators are supported")
        hints = _hints(self.func, self.name)
        params: list[tuple[str, Any]] = []
        for arg in a.args:
            if arg.arg not in hints:
                raise self.error(arg, f"parameter {arg.arg!r} has no type annotation")
            k = self.tr.kind(hints[arg.arg], f"{self.name} parameter {arg.arg!r}")
            params.append((arg.arg, k))
            if isinstance(k, StateRef | ParamsRef):
                self.aliases[arg.arg] = k
            else:
                self.args[arg.arg] = k
                self.cnames[arg.arg] = self._cname(arg.arg)
        if "return" not in hints:
            raise self.error(fd, "the return type has no annotation")
        self.ret = self.tr.kind(hints["return"], f"{self.name} return")
        if not isinstance(self.ret, str):
            raise self.error(fd, "expected a scalar return type or None")
        body = fd.body
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                and isinstance(body[0].value.value, str):
            para = " ".join(body[0].value.value.strip().split("\n\n")[0].split())
            doc = para.split(". ")[0].rstrip(".").replace("*/", "* /")
            self.cursor = body[0].end_lineno or 0
            body = body[1:]
        else:
            doc = ""
            self.cursor = fd.body[0].lineno - 1
        self.block(body, 1)
        if self.ret != VOID and not _ends_in_return(body):
            raise self.error(fd, "every path must end in a return (the C has no implicit one)")
        self.drop_unread()
        cparams = ["wheelslip_ctrl_state *s"] if self.needs_s else []
        for pname, k in params:
            if isinstance(k, Array):
                cparams.append(f"const ws_real *{self.cnames[pname]}")
            elif isinstance(k, str):
                cparams.append(f"{C_TYPES[k]} {self.cnames[pname]}")
        decls = []
        for t in (REAL, INT):
            names = [self.cnames[n] for n, k in self.locals.items()
                     if C_TYPES[k] == C_TYPES[t] and n not in self.args]
            if names:
                decls.append(f"    {C_TYPES[t]} {', '.join(names)};")
        cname = self.tree.name
        head = wrap(f"/* {doc} ({self.func.__module__}.{self.name}) */", "   ") if doc else []
        sig = wrap(f"static {C_TYPES[self.ret]} {cname}({', '.join(cparams) or 'void'})",
                   " " * (len(C_TYPES[self.ret]) + len(cname) + 8))
        # a parameter only a folded branch read (the layout's other mode): said unused
        text = "\n".join(self.lines)
        unused = [f"    (void){self.cnames[n]};  /* not read in this layout */"
                  for n, k in params if isinstance(k, Array | str)
                  and not re.search(rf"\b{self.cnames[n]}\b", text)]
        body_lines = [w for line in decls + unused + self.lines for w in wrap(line)]
        text = "\n".join([*head, *sig, "{", *body_lines, "}"]) + "\n"
        return CFunction(cname, self.needs_s, params, self.ret, text)

    def drop_unread(self) -> None:
        """Assignments to locals that are never read (in this controller's layout) go: a call on
        the right stays as a statement; the declaration goes with them."""
        out: list[str] = []
        for line in self.lines:
            if "\0" in line:
                indent, name, has_call, rhs, assign = line.split("\0")
                if name in self.reads or name in self.args:
                    line = indent + assign
                elif has_call == "1":
                    line = f"{indent}{rhs};"
                else:
                    if out and out[-1].startswith(indent + "/*"):  # its comment goes with it
                        out.pop()
                    continue
            out.append(line)
        self.lines = out
        for name in [n for n in self.locals if n not in self.reads]:
            del self.locals[name]

    def _cname(self, name: str) -> str:
        return name + "_" if name in _C_RESERVED else name

    def emit(self, depth: int, text: str) -> None:
        self.lines.append("    " * depth + text if not text.startswith("#") else text)

    def comment(self, node: ast.stmt, depth: int, header_end: int) -> None:
        found = [self.comments[n] for n in range(self.cursor + 1, header_end + 1)
                 if n in self.comments]
        self.cursor = max(self.cursor, header_end)
        if found:
            self.emit(depth, "/* " + " ".join(found) + " */")

    # --- statements --------------------------------------------------------------------------
    def block(self, body: list[ast.stmt], depth: int) -> None:
        for st in body:
            self.stmt(st, depth)

    def stmt(self, st: ast.stmt, depth: int) -> None:
        if isinstance(st, ast.If):
            self.comment(st, depth, st.test.end_lineno or st.lineno)
            self.if_(st, depth)
        elif isinstance(st, ast.For):
            self.comment(st, depth, st.iter.end_lineno or st.lineno)
            self.for_(st, depth)
        else:
            self.comment(st, depth, st.end_lineno or st.lineno)
            self.simple(st, depth)

    def simple(self, st: ast.stmt, depth: int) -> None:
        if isinstance(st, ast.Pass):
            return
        if isinstance(st, ast.Return):
            if st.value is None:
                if self.ret != VOID:
                    raise self.error(st, "a bare return in a function returning a value")
                self.emit(depth, "return;")
                return
            v = self.value(st.value)
            self.check_assign(st, self.ret, v, "the return value")
            self.emit(depth, f"return {v.code};")
            return
        if isinstance(st, ast.Expr):
            if isinstance(st.value, ast.Call):
                self.emit(depth, f"{self.expr(st.value).code};")
                return
            raise self.error(st, "an expression statement other than a call")
        if isinstance(st, ast.Assign):
            if len(st.targets) != 1:
                raise self.error(st, "chained assignment (a = b = ...): one target per line")
            tgt = st.targets[0]
            if isinstance(tgt, ast.Tuple | ast.List):
                raise self.error(st, "tuple assignment: write one assignment per line (the C "
                                     "assigns in order)")
            if isinstance(tgt, ast.Name):
                self.assign_name(st, tgt.id, st.value, depth)
                return
            lhs, t = self.place(tgt)
            v = self.value(st.value)
            self.check_assign(st, t, v, f"{lhs}")
            self.emit(depth, f"{lhs} = {v.code};")
            return
        if isinstance(st, ast.AugAssign):
            ops = {ast.Add: "+=", ast.Sub: "-=", ast.Mult: "*=", ast.Div: "/="}
            op = ops.get(type(st.op))
            if op is None:
                raise self.error(st, f"augmented assignment {type(st.op).__name__}")
            if isinstance(st.target, ast.Name):
                name = st.target.id
                t = self.locals.get(name, self.args.get(name))
                if t is None:
                    raise self.error(st, f"{name!r} is updated before it is assigned")
                lhs = self.cnames[name]
            else:
                lhs, t = self.place(st.target)
            v = self.value(st.value)
            if t == BOOL or v.type == BOOL or (t == INT and (v.type != INT or op == "/=")):
                raise self.error(st, f"{op} of a {v.type} into a {t}")
            self.emit(depth, f"{lhs} {op} {v.code};")
            return
        if isinstance(st, ast.Break | ast.Continue):
            self.emit(depth, "break;" if isinstance(st, ast.Break) else "continue;")
            return
        raise self.error(st, f"statement {type(st).__name__} is not in the C subset")

    def assign_name(self, st: ast.stmt, name: str, node: ast.expr, depth: int) -> None:
        v = self.expr(node)
        if isinstance(v, StateRef | ParamsRef):
            if name in self.locals or name in self.args or self.aliases.get(name, v) != v:
                raise self.error(st, f"{name!r}: an alias of a block must not be reassigned")
            self.aliases[name] = v
            return
        if isinstance(v, _Ex) and isinstance(v.type, Array) and v.code.startswith("s->"):
            # an alias of a state array (``wv = state.diag.w``): its reads are the field's
            if name in self.locals or name in self.args or self.aliases.get(name, v) != v:
                raise self.error(st, f"{name!r}: an alias of a state array must not be "
                                     "reassigned")
            self.aliases[name] = v
            return
        if not isinstance(v, _Ex) or v.type == VOID or isinstance(v.type, Array):
            raise self.error(st, f"{name!r}: expected a scalar value")
        if name in self.aliases:
            raise self.error(st, f"{name!r} is an alias of a block, assigned a value here")
        if name in self.args:
            t = self.args[name]
        elif name in self.locals:
            t = self.locals[name]
        else:
            t = self.locals[name] = v.type
            self.cnames[name] = self._cname(name)
        self.check_assign(st, t, v, repr(name))
        has_call = any(isinstance(x, ast.Call) for x in ast.walk(node))
        # marked: dropped at the end if the local is never read (its reads were folded away)
        self.emit(depth, f"\0{name}\0{int(has_call)}\0{v.code}\0{self.cnames[name]} = {v.code};")

    def check_assign(self, st: ast.AST, t: Any, v: _Ex, what: str) -> None:
        ok = t == v.type or (t == REAL and v.type == INT)
        if not ok:
            raise self.error(st, f"{what} is a {t}, assigned a {v.type} (Python and C would "
                                 "differ)")

    def place(self, node: ast.expr) -> tuple[str, Any]:
        """C lvalue and type of an attribute or subscript target."""
        if isinstance(node, ast.Attribute):
            base = self.expr(node.value)
            if isinstance(base, ParamsRef):
                raise self.error(node, f"parameters are read-only ({base.cls.__name__}."
                                       f"{node.attr})")
            v = self.expr(node)
            if not isinstance(v, _Ex):
                raise self.error(node, "a block cannot be assigned")
            return v.code, v.type
        if isinstance(node, ast.Subscript):
            if not self.value(node.value).code.startswith("s->"):
                raise self.error(node, "only state arrays can be assigned element-wise")
            v = self.value(node)
            return v.code, v.type
        raise self.error(node, f"assignment target {type(node).__name__}")

    def if_(self, st: ast.If, depth: int, chained: bool = False) -> None:
        test = st.test
        if isinstance(test, ast.Name) and test.id in self.tr.target.preprocessor \
                and test.id not in self.locals:
            macro = self.tr.target.preprocessor[test.id]
            self.emit(depth, f"#ifdef {macro}")
            self.block(st.body, depth)
            if st.orelse:
                self.emit(depth, "#else")
                self.block(st.orelse, depth)
            self.emit(depth, "#endif")
            return
        c = self.cond(test)
        if c.static is not _NO_STATIC:  # decided at generation time: only the branch taken
            taken = st.body if c.static else st.orelse
            if not c.static:  # the comments of the branch not taken go with it
                self.cursor = max(self.cursor, st.body[-1].end_lineno or 0)
            if chained and taken:
                self.emit(depth - 1, "} else {")
            self.block(taken, depth)
            self.cursor = max(self.cursor, st.end_lineno or 0)
            return
        self.emit(depth - 1 if chained else depth, ("} else if (" if chained else "if (")
                  + c.code + ") {")
        inner = depth if chained else depth + 1
        self.block(st.body, inner)
        orelse = st.orelse
        if len(orelse) == 1 and isinstance(orelse[0], ast.If):
            self.comment(orelse[0], inner, orelse[0].test.end_lineno or orelse[0].lineno)
            self.if_(orelse[0], inner, chained=True)
        elif orelse:
            self.emit(inner - 1, "} else {")
            self.block(orelse, inner)
        if not chained:
            self.emit(depth, "}")

    def for_(self, st: ast.For, depth: int) -> None:
        if st.orelse:
            raise self.error(st, "for ... else")
        it = st.iter
        if not (isinstance(st.target, ast.Name) and isinstance(it, ast.Call)
                and isinstance(it.func, ast.Name) and it.func.id == "range"
                and 1 <= len(it.args) <= 3 and not it.keywords):
            raise self.error(st, "only `for name in range(...)` loops are supported")
        args = [self.value(a) for a in it.args]
        if any(a.type != INT for a in args):
            raise self.error(st, "range() arguments must be ints")
        start, stop, step = ("0", args[0], 1) if len(args) == 1 else (
            args[0].code, args[1], args[2].static if len(args) == 3 else 1)
        if not isinstance(step, int) or step == 0:
            raise self.error(st, "range() step must be a constant int other than 0")
        name = st.target.id
        for node in ast.walk(ast.Module(body=st.body, type_ignores=[])):
            if isinstance(node, ast.Name) and node.id == name and isinstance(node.ctx, ast.Store):
                raise self.error(node, f"the loop variable {name!r} is assigned in the loop")
        if name not in self.locals:
            self.locals[name] = INT
            self.cnames[name] = self._cname(name)
        elif self.locals[name] != INT:
            raise self.error(st, f"{name!r} is a {self.locals[name]}, used as a loop counter")
        self.reads.add(name)
        v = self.cnames[name]
        cmp = "<" if step > 0 else ">"
        inc = (f"++{v}" if step == 1 else f"--{v}" if step == -1
               else f"{v} += {step}" if step > 0 else f"{v} -= {-step}")
        self.emit(depth, f"for ({v} = {start}; {v} {cmp} {stop.code}; {inc}) {{")
        self.block(st.body, depth + 1)
        self.emit(depth, "}")

    # --- expressions -------------------------------------------------------------------------
    def value(self, node: ast.expr) -> _Ex:
        v = self.expr(node)
        if not isinstance(v, _Ex):
            raise self.error(node, "a block (state or parameters) used as a value")
        if v.type == VOID:
            raise self.error(node, "a function without a return value used as a value")
        return v

    def cond(self, node: ast.expr) -> _Ex:
        v = self.value(node)
        if isinstance(v.type, Array):
            raise self.error(node, "an array used as a condition")
        return v

    def sub(self, v: _Ex, prec: int) -> str:
        """``v``'s code, parenthesised unless it binds at least as tight as ``prec``."""
        return v.code if v.prec >= prec else f"({v.code})"

    def literal(self, value: Any, node: ast.AST) -> _Ex:
        if isinstance(value, bool):
            return _Ex("1" if value else "0", _PRIM, BOOL, value)
        if isinstance(value, int):
            return _Ex(str(value), _PRIM if value >= 0 else _UNARY, INT, value)
        if isinstance(value, float):
            return _Ex(c_real(value), _PRIM, REAL, value)
        raise self.error(node, f"constant {value!r} is not a number")

    def expr(self, node: ast.expr) -> Any:  # noqa: C901 - one dispatch over the node types
        if isinstance(node, ast.Constant):
            return self.literal(node.value, node)
        if isinstance(node, ast.Name):
            return self.load_name(node)
        if isinstance(node, ast.Attribute):
            return self.attribute(node)
        if isinstance(node, ast.Subscript):
            base = self.value(node.value)
            if not isinstance(base.type, Array):
                raise self.error(node, "subscript of a non-array")
            idx = self.value(node.slice)
            if idx.type != INT:
                raise self.error(node, "array index must be an int")
            if isinstance(idx.static, int) and idx.static < 0:
                raise self.error(node, "negative index (Python counts from the end, C does not)")
            return _Ex(f"{self.sub(base, _POSTFIX)}[{idx.code}]", _POSTFIX, base.type.elem)
        if isinstance(node, ast.UnaryOp):
            v = self.value(node.operand)
            if isinstance(node.op, ast.Not):
                st = (not v.static) if v.static is not _NO_STATIC else _NO_STATIC
                if st is not _NO_STATIC:
                    return self.literal(st, node)
                return _Ex("!" + self.sub(v, _UNARY), _UNARY, BOOL)
            if isinstance(node.op, ast.USub | ast.UAdd):
                if v.type == BOOL:
                    raise self.error(node, "arithmetic on a bool")
                if isinstance(node.op, ast.UAdd):
                    return v
                if v.static is not _NO_STATIC and not v.code.isidentifier():
                    return self.literal(-v.static, node)
                return _Ex("-" + self.sub(v, _UNARY), _UNARY, v.type)
            raise self.error(node, f"operator {type(node.op).__name__}")
        if isinstance(node, ast.BinOp):
            return self.binop(node)
        if isinstance(node, ast.Compare):
            return self.compare(node)
        if isinstance(node, ast.BoolOp):
            return self.boolop(node)
        if isinstance(node, ast.IfExp):
            c = self.cond(node.test)
            if c.static is not _NO_STATIC:
                return self.value(node.body if c.static else node.orelse)
            a = self.value(node.body)
            b = self.value(node.orelse)
            t = _join(a.type, b.type)
            if t is None:
                raise self.error(node, f"conditional of a {a.type} and a {b.type}")
            return _Ex(f"{self.sub(c, _OR)} ? {self.sub(a, _OR)} : {self.sub(b, _OR)}", _TERN, t)
        if isinstance(node, ast.Call):
            return self.call(node)
        raise self.error(node, f"expression {type(node).__name__} is not in the C subset")

    def load_name(self, node: ast.Name) -> Any:
        n = node.id
        if n in self.aliases:
            return self.aliases[n]
        if n in self.locals or n in self.args:
            self.reads.add(n)
            return _Ex(self.cnames[n], _PRIM, self.locals.get(n, self.args.get(n)))
        if n == "abs" and n not in self.globals:
            return abs
        if n in self.globals:
            value = self.globals[n]
            if n in self.tr.target.names:
                lit = self.literal(value, node)
                return _Ex(self.tr.target.names[n], _PRIM, lit.type, value)
            if isinstance(value, bool):
                raise self.error(node, f"module constant {n!r} (a bool) is only supported as "
                                       "`if NAME:` of a preprocessor switch")
            if isinstance(value, int | float):
                return self.literal(value, node)
            return value
        if hasattr(builtins, n):
            raise self.error(node, f"builtin {n} is not in the C subset (of the builtins, only "
                                   "abs and range are)")
        raise self.error(node, f"name {n!r} is not defined")

    def attribute(self, node: ast.Attribute) -> Any:
        base = self.expr(node.value)
        a = node.attr
        if isinstance(base, types.ModuleType):
            if base is math and a == "pi":
                return self.literal(math.pi, node)
            if base is math and a in ("sin", "isfinite"):
                return getattr(math, a)
            raise self.error(node, f"{base.__name__}.{a} is not in the C subset")
        if isinstance(base, StateRef):
            hints = _hints(base.cls, base.cls.__name__)
            if a not in hints:
                raise self.error(node, f"{base.cls.__name__} has no field {a!r}")
            k = self.tr.kind(hints[a], f"{base.cls.__name__}.{a}")
            if isinstance(k, StateRef):
                return k
            self.needs_s = True
            return _Ex(f"s->{base.prefix}{a}", _POSTFIX, k)
        if isinstance(base, ParamsRef):
            key = (base.cls, a)
            if key in self.tr.target.static:
                return self.literal(self.tr.target.static[key], node)
            if key in self.tr.target.params:
                code = self.tr.target.params[key]
                hints = _hints(base.cls, base.cls.__name__)
                k = self.tr.kind(hints[a], f"{base.cls.__name__}.{a}") if a in hints else REAL
                if "s->" in code or (self.tr.target.params_in_state
                                     and code.startswith("WSC_")):
                    self.needs_s = True
                prec = _PRIM if code.isidentifier() or code.startswith("(") else _POSTFIX
                return _Ex(code, prec, k)
            hints = _hints(base.cls, base.cls.__name__)
            if a in hints:
                k = self.tr.kind(hints[a], f"{base.cls.__name__}.{a}")
                if isinstance(k, ParamsRef):
                    return k
            raise self.error(node, f"no C constant is bound to {base.cls.__name__}.{a} (add it "
                                   "to the constants of wheelslip.codegen.generate)")
        raise self.error(node, f"attribute .{a} of a value that is not a block or math")

    def binop(self, node: ast.BinOp) -> _Ex:
        if isinstance(node.op, ast.BitOr | ast.BitAnd):
            return self.bitop(node)
        ops = {ast.Add: ("+", _ADD), ast.Sub: ("-", _ADD), ast.Mult: ("*", _MUL),
               ast.Div: ("/", _MUL)}
        if type(node.op) not in ops:
            raise self.error(node, f"operator {type(node.op).__name__} is not in the C subset")
        op, prec = ops[type(node.op)]
        a = self.value(node.left)
        b = self.value(node.right)
        if BOOL in (a.type, b.type) or isinstance(a.type, Array) or isinstance(b.type, Array):
            raise self.error(node, f"arithmetic on a {a.type} and a {b.type}")
        t = REAL if REAL in (a.type, b.type) or op == "/" else INT
        if a.static is not _NO_STATIC and b.static is not _NO_STATIC \
                and not a.code.isidentifier() and not b.code.isidentifier():
            value = {"+": a.static + b.static, "-": a.static - b.static,
                     "*": a.static * b.static, "/": a.static / b.static}[op]
            return self.literal(float(value) if t == REAL else value, node)
        left = self.sub(a, prec)
        if op == "/" and a.type == INT and b.type == INT:
            left = f"(ws_real){self.sub(a, _UNARY)}"
        return _Ex(f"{left} {op} {self.sub(b, prec + 1)}", prec, t)

    def bitop(self, node: ast.BinOp) -> _Ex:
        """``a | b``, ``a & b`` of two ints (bit fields such as the fault code); C binds them
        below the comparisons, Python above: the precedence parenthesises them."""
        op, prec = ("|", _BITOR) if isinstance(node.op, ast.BitOr) else ("&", _BITAND)
        a = self.value(node.left)
        b = self.value(node.right)
        if a.type != INT or b.type != INT:
            raise self.error(node, f"bit operator {op} of a {a.type} and a {b.type} (ints only)")
        if a.static is not _NO_STATIC and b.static is not _NO_STATIC \
                and not a.code.isidentifier() and not b.code.isidentifier():
            return self.literal(a.static | b.static if op == "|" else a.static & b.static, node)
        return _Ex(f"{self.sub(a, prec)} {op} {self.sub(b, prec + 1)}", prec, INT)

    def compare(self, node: ast.Compare) -> _Ex:
        ops = {ast.Lt: ("<", _REL), ast.LtE: ("<=", _REL), ast.Gt: (">", _REL),
               ast.GtE: (">=", _REL), ast.Eq: ("==", _EQ), ast.NotEq: ("!=", _EQ)}
        items = [node.left, *node.comparators]
        vals = [self.value(x) for x in items]
        for x in items[1:-1]:
            if not isinstance(x, ast.Name | ast.Attribute | ast.Constant | ast.UnaryOp):
                raise self.error(x, "the middle of a chained comparison must be a plain name "
                                    "(it is evaluated twice in C)")
        parts = []
        statics = []
        for op_node, a, b in zip(node.ops, vals[:-1], vals[1:], strict=True):
            if type(op_node) not in ops:
                raise self.error(node, f"comparison {type(op_node).__name__} is not in the C "
                                       "subset")
            op, prec = ops[type(op_node)]
            if isinstance(a.type, Array) or isinstance(b.type, Array):
                raise self.error(node, "comparison of an array")
            if a.static is not _NO_STATIC and b.static is not _NO_STATIC:
                statics.append({"<": a.static < b.static, "<=": a.static <= b.static,
                                ">": a.static > b.static, ">=": a.static >= b.static,
                                "==": a.static == b.static, "!=": a.static != b.static}[op])
            parts.append(f"{self.sub(a, prec + 1)} {op} {self.sub(b, prec + 1)}")
        if len(statics) == len(parts):
            return self.literal(all(statics), node)
        if len(parts) == 1:
            return _Ex(parts[0], ops[type(node.ops[0])][1], BOOL)
        return _Ex(" && ".join(parts), _AND, BOOL)

    def boolop(self, node: ast.BoolOp) -> _Ex:
        is_and = isinstance(node.op, ast.And)
        prec = _AND if is_and else _OR
        parts = []
        for x in node.values:
            v = self.cond(x)
            if v.static is not _NO_STATIC:
                if bool(v.static) != is_and:  # False in `and`, True in `or`: decided
                    return self.literal(not is_and, node)
                continue  # True in `and`, False in `or`: drops out
            parts.append(self.sub(v, _AND + 1))  # && within || in parentheses (-Wparentheses)
        if not parts:
            return self.literal(is_and, node)
        if len(parts) == 1:
            return _Ex(parts[0], prec + 1, BOOL)
        return _Ex((" && " if is_and else " || ").join(parts), prec, BOOL)

    def call(self, node: ast.Call) -> _Ex:
        if node.keywords:
            raise self.error(node, "keyword arguments are not supported")
        f = self.expr(node.func)
        args = node.args
        if f is math.sin or f is math.isfinite or f is abs:
            if len(args) != 1:
                raise self.error(node, "expected one argument")
            v = self.value(args[0])
            if v.type != REAL and f is not math.isfinite:
                raise self.error(node, f"{f.__name__}() of a {v.type}")
            cname = {math.sin: "WS_SIN", math.isfinite: "isfinite", abs: "WS_FABS"}[f]
            return _Ex(f"{cname}({v.code})", _POSTFIX, BOOL if f is math.isfinite else REAL)
        if not (isinstance(f, types.FunctionType)
                and f.__module__.startswith(self.tr.target.modules)):
            raise self.error(node, f"call of {ast.unparse(node.func)}: only math.sin, "
                                   "math.isfinite, abs and functions of "
                                   f"{', '.join(self.tr.target.modules)} are supported")
        callee = self.tr.function(f)
        if len(args) != len(callee.params):
            raise self.error(node, f"{callee.name}() takes {len(callee.params)} arguments")
        cargs = ["s"] if callee.needs_s else []
        if callee.needs_s:
            self.needs_s = True
        for (pname, k), x in zip(callee.params, args, strict=True):
            v = self.expr(x)
            if isinstance(k, StateRef):
                if not (isinstance(v, StateRef) and v.cls is k.cls):
                    raise self.error(x, f"{callee.name}({pname}): expected a {k.cls.__name__}")
            elif isinstance(k, ParamsRef):
                if not (isinstance(v, ParamsRef) and v.cls is k.cls):
                    raise self.error(x, f"{callee.name}({pname}): expected a {k.cls.__name__}")
            else:
                if not isinstance(v, _Ex):
                    raise self.error(x, f"{callee.name}({pname}): expected a value")
                if isinstance(k, Array) != isinstance(v.type, Array) or (
                        isinstance(k, str) and not (k == v.type or (k == REAL and v.type == INT))):
                    raise self.error(x, f"{callee.name}({pname}): expected a {k}, got a "
                                        f"{v.type}")
                cargs.append(v.code)
        return _Ex(f"{callee.name}({', '.join(cargs)})", _POSTFIX, callee.ret)


#: Generated lines are wrapped to this width (the project's C style).
LINE_WIDTH = 99


def wrap(line: str, indent: str | None = None) -> list[str]:
    """``line`` broken at spaces before a binary operator (or after a comma) into lines of at
    most :data:`LINE_WIDTH` where possible; continuation lines get ``indent`` (default: the
    line's own indent + 4). Comments break at any space."""
    if len(line) <= LINE_WIDTH or line.startswith("#"):
        return [line]
    lead = line[: len(line) - len(line.lstrip())]
    is_comment = line.lstrip().startswith("/*")
    cont = indent if indent is not None else lead + ("   " if is_comment else "    ")
    out = []
    while len(line) > LINE_WIDTH:
        cut = -1
        for i in range(min(LINE_WIDTH, len(line) - 1), len(lead) + 1, -1):
            if line[i] != " ":
                continue
            nxt = line[i + 1 : i + 3]
            if is_comment or line[i - 1] == "," or nxt[:1] in "+-*/?:" and nxt[1:2] == " " \
                    or nxt in ("&&", "||"):
                cut = i
                break
        if cut < 0:
            break
        out.append(line[:cut].rstrip())
        line = cont + line[cut + 1 :].lstrip()
    out.append(line)
    return out


def _join(a: Any, b: Any) -> Any:
    if a == b:
        return a
    if {a, b} == {REAL, INT}:
        return REAL
    return None


def _ends_in_return(body: list[ast.stmt]) -> bool:
    if not body:
        return False
    last = body[-1]
    if isinstance(last, ast.Return):
        return True
    if isinstance(last, ast.If):
        return _ends_in_return(last.body) and _ends_in_return(last.orelse)
    return False


def state_fields(cls: type, target: Target, prefix: str = "") -> list[tuple[str, Any, Any]]:
    """The flattened fields ``(c name, dataclass field, owner class)`` of a state dataclass and
    its sub-states, in declaration order."""
    out = []
    for f in fields(cls):
        t = _strip_optional(_hints(cls, cls.__name__)[f.name])
        if isinstance(t, type) and t in target.states:
            out.extend(state_fields(t, target, target.states[t]))
        else:
            out.append((prefix + f.name, f, cls))
    return out
