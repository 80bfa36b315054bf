"""Machine code built at installation for the compiled functions a run calls from Python.

numba compiles a function on its first call and caches it on disk; a fresh installation's first
``simulate`` spent about 20 s in numba's type inference (the plant, its RK4, the closed loop and
the tire API's loops), and every later process still paid numba's set-up (about 0.5 s) to load
the cached code. The package's build (``setup.py``) therefore compiles these entry points ahead
of time into two extension modules (:data:`EXTENSIONS`), with numba's own AOT compiler
(:mod:`numba.pycc`): the same numba functions and options, loaded as a plain extension.

Each entry point is declared where it is defined, with its one signature::

    ARRAY_LOOPS = (ahead("forces_mf52", _array_loop_of(False), "void(f8[:, ::1], ...)"), ...)

:func:`ahead` returns a callable that runs the extension's code when (a) the extension is
installed, (b) it was built from the source on disk and for this processor (a digest of every
module the entry points depend on and of the processor, :func:`source_stamp`) and (c) the
arguments have the signature's types (the extension converts nothing and checks nothing: a
strided or integer array would be read as contiguous doubles). Otherwise it calls the numba
dispatcher, which compiles (or loads from numba's cache) on first use as before: a package
edited after installation stays right, only slower until it is reinstalled. ``WHEELSLIP_AOT=0``
turns the extension off (the tests compare the two).

Results are equal bit for bit: the same numba functions, compiled by the same LLVM (no fused
multiply-adds and no reassociation either way).
"""

from __future__ import annotations

import hashlib
import importlib
import os
import platform
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import jit_cache
from .jit import Lazy, ready

#: The modules that declare entry points (imported by :func:`build`).
MODULES = ("wheelslip.sim.compiled", "wheelslip.tire.kernel", "wheelslip.vehicle.integrate",
           "wheelslip.vehicle.sensors")
#: The extension modules, one per part of the entry points: the MF 6.x versions (name ending
#: ``_mf6``) and the rest, built side by side (two processes: the build takes half as long).
EXTENSIONS = {"common": "wheelslip._aot", "mf6": "wheelslip._aot_mf6"}
#: The environment variable that turns the extension off (``0``), at installation too.
ENV = "WHEELSLIP_AOT"

#: name -> entry point, filled as the modules of :data:`MODULES` are imported.
REGISTRY: dict[str, AheadOfTime] = {}


def _host() -> tuple[str, str]:
    """This processor's LLVM name and features: what the extension is compiled for, as numba's
    own compilation is (vector instructions)."""
    import llvmlite.binding as ll

    return ll.get_host_cpu_name(), ll.get_host_cpu_features().flatten()


def _machine() -> str:
    """This processor, as the extension's stamp tells it apart from another: the kernel's
    description of it (read without loading LLVM, which took 40-70 ms), else LLVM's."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return " ".join(_host())
    lines = [ln for ln in text.splitlines()
             if ln.split(":")[0].strip() in ("vendor_id", "model name", "flags", "Features")]
    return platform.machine() + "\n" + "\n".join(dict.fromkeys(lines))


def source_stamp() -> int:
    """A 60-bit digest of the source of every module in :data:`MODULES`, their package imports,
    this module and the processor (:func:`_host`): what the extension was built from and for
    (its ``source_stamp()``)."""
    h = hashlib.sha256(_machine().encode())
    for name in (*MODULES, __name__):
        rel = Path(*name.split(".")[1:]).with_suffix(".py")
        h.update(jit_cache.dependency_digest(str(jit_cache.PKG_DIR / rel)).encode())
    return int(h.hexdigest()[:15], 16)


def part_of(name: str) -> str:
    """The part (:data:`EXTENSIONS`) that holds entry point ``name``."""
    return "mf6" if name.endswith("_" + VERSIONS[1]) else "common"


_extensions: dict[str, Any] = {}


def extension(part: str = "common") -> Any:
    """The installed extension module of ``part`` if it is enabled and built from this source,
    else None."""
    if part not in _extensions:
        mod = None
        if os.environ.get(ENV, "1") != "0":
            try:
                mod = importlib.import_module(EXTENSIONS[part])
            except ImportError:
                pass
            if mod is not None and mod.source_stamp() != source_stamp():
                mod = None
        _extensions[part] = mod
    return _extensions[part]


@dataclass(frozen=True)
class _Array:
    """An array argument of a signature: dtype, dimensions, C order; written or only read."""

    dtype: np.dtype
    ndim: int
    writable: bool = True

    def __call__(self, *args: Any) -> tuple:  # ``f8[::1](...)``: the arguments
        return args


class _Scalar:
    """A scalar type of a signature string; ``f8[:, ::1]`` is a C-ordered 2-D array of it."""

    def __init__(self, dtype: str) -> None:
        self.dtype = np.dtype(dtype)

    def __getitem__(self, index: Any) -> _Array:
        dims = index if isinstance(index, tuple) else (index,)
        full = slice(None)
        if dims[-1] != slice(None, None, 1) or any(d != full for d in dims[:-1]):
            raise TypeError(f"ahead-of-time signature: {index!r} is not a C-ordered array")
        return _Array(self.dtype, len(dims))

    def __call__(self, *args: Any) -> tuple:  # ``f8(...)``: the arguments
        return args


def _array(scalar: _Scalar, ndim: int, layout: str, readonly: bool = False) -> _Array:
    if layout != "C":
        raise TypeError(f"ahead-of-time signature: layout {layout!r} is not C")
    return _Array(scalar.dtype, ndim, not readonly)


#: The names of numba's signature strings that the entry points use, for :func:`arguments`.
_NAMES: dict[str, Any] = {
    "f8": _Scalar("float64"), "i8": _Scalar("int64"), "i4": _Scalar("int32"),
    "u1": _Scalar("uint8"), "b1": _Scalar("bool"),
    "void": _Scalar("float64"),  # a return type only: calling it gives the arguments
    "Array": _array, "Tuple": tuple,
}


def arguments(signature: str) -> tuple:
    """The arguments of a numba signature string (``"f8(f8, i8[::1])"``) as checkable types,
    read without numba (a run through the extension never imports it)."""
    return eval(signature, {"__builtins__": {}}, _NAMES)  # noqa: S307 - the package's own text


def _checker(signature: str) -> Callable[[tuple], bool]:
    """A test that a call's arguments have exactly the types of ``signature``, in what the
    extension reads: dtype, dimensions, C order and alignment and, for a written array,
    writability; the scalars numba types as int64, float64 and bool (a float32 or an int32
    would be another compilation, with other numbers). Generated as one expression: a plant
    step from Python calls it every period (12 arguments in about 1 us)."""
    scope: dict[str, Any] = {"nd": np.ndarray, "f64": np.float64, "i64": np.int64,
                             "b_": np.bool_}

    def test(ty: Any, a: str) -> str:
        if isinstance(ty, _Array):
            scope[f"dt{len(scope)}"] = ty.dtype
            dt = f"dt{len(scope) - 1}"
            flags = f"(f := {a}.flags).c_contiguous and f.aligned"
            if ty.writable:
                flags += " and f.writeable"
            # ``is`` first (numpy's builtin dtypes are one object; not those of arrays the
            # extension made, nor those of ctypes views)
            dtype = f"({a}.dtype is {dt} or {a}.dtype == {dt})"
            return f"(type({a}) is nd and {dtype} and {a}.ndim == {ty.ndim} and {flags})"
        if isinstance(ty, tuple):
            parts = " and ".join(test(t, f"{a}[{k}]") for k, t in enumerate(ty))
            return f"(type({a}) is tuple and len({a}) == {len(ty)} and {parts})"
        kind = ty.dtype if isinstance(ty, _Scalar) else None
        if kind == np.dtype(bool):
            return f"(type({a}) is bool or type({a}) is b_)"
        if kind == np.dtype(np.int64):
            return f"(type({a}) is int or type({a}) is i64)"
        if kind == np.dtype(np.float64):
            return f"(type({a}) is float or type({a}) is f64)"
        raise TypeError(f"ahead-of-time signature: unsupported argument type {ty!r}")

    types = arguments(signature)
    names = [f"a{k}" for k in range(len(types))]
    body = " and ".join(test(t, n) for t, n in zip(types, names, strict=True)) or "True"
    unpack = f"    {', '.join(names)}, = args\n" if names else ""
    code = (f"def check(args):\n    if len(args) != {len(names)}:\n        return False\n"
            f"{unpack}    return {body}\n")
    exec(code, scope)  # noqa: S102 - generated from the package's own signature strings
    return scope["check"]


class AheadOfTime:
    """A numba function called from Python, run from the extension when it can be (see the
    module's docstring). ``jit`` is the dispatcher, ``signature`` numba's signature string."""

    __slots__ = ("name", "jit", "signature", "_fn", "_check")

    def __init__(self, name: str, jit: Any, signature: str) -> None:
        self.name, self.jit, self.signature = name, jit, signature
        self._fn: Any = None
        self._check: Callable[[tuple], bool] | None = None

    def _resolve(self) -> Any:
        fn = self._fn
        if fn is None:
            ext = extension(part_of(self.name))
            fn = self._fn = getattr(ext, self.name, False) if ext is not None else False
            if fn is not False:
                self._check = _checker(self.signature)
        return fn

    def __call__(self, *args: Any) -> Any:
        fn = self._fn if self._fn is not None else self._resolve()
        if fn is not False and self._check(args):  # type: ignore[misc]
            return fn(*args)
        return self.jit(*args)

    def trusted(self, *args: Any) -> Callable:
        """The extension's function itself, unchecked, if ``args`` pass the check, else this
        entry: for a caller that passes the same arrays (and scalars of the same types) on
        every call, and looks at their identity (a plant step, every period)."""
        fn = self._resolve()
        return fn if fn is not False and self._check(args) else self  # type: ignore[misc]

    def reset(self) -> None:
        """Look the extension up again at the next call (after :data:`ENV` changed)."""
        self._fn = None


def ahead(name: str, jit: Any, signature: str) -> AheadOfTime:
    """Declare the dispatcher ``jit`` an entry point built ahead of time as ``name`` with the
    numba ``signature`` (e.g. ``"f8(f8, f8[::1])"``); returns the callable to use from Python."""
    if name in REGISTRY:
        raise ValueError(f"ahead-of-time entry point {name!r} declared twice")
    entry = REGISTRY[name] = AheadOfTime(name, jit, signature)
    return entry


#: The names of the tire versions' entry points (``_mf6``: the part :func:`part_of` tells apart).
VERSIONS = ("mf52", "mf6")


def ahead_versions(stem: str, jits: tuple[Any, Any], signature: str) -> tuple[AheadOfTime, ...]:
    """:func:`ahead` of a function's MF 5.2 and MF 6.x dispatchers ``jits`` (one signature),
    as ``<stem>_mf52`` and ``<stem>_mf6``, indexed as ``jits`` by the tire version."""
    return tuple(ahead(f"{stem}_{v}", f, signature) for v, f in zip(VERSIONS, jits, strict=True))


def reset() -> None:
    """Forget the extension lookup (the tests switch :data:`ENV`)."""
    _extensions.clear()
    for entry in REGISTRY.values():
        entry.reset()


def _forwarder(name: str, jit: Any, n_args: int) -> Callable:
    """A function of ``n_args`` arguments that calls ``jit``: what the extension exports, so
    that the entry point keeps its own numba options (error model, no reference counting)."""
    args = ", ".join(f"a{i}" for i in range(n_args))
    scope: dict[str, Any] = {"_jit": jit}
    exec(f"def {name}({args}):\n    return _jit({args})\n", scope)  # noqa: S102
    return scope[name]


def _build_part(part: str, target: Path, verbose: bool) -> Path:
    """Compile the entry points of ``part`` into the extension file ``target``."""
    from numba.core.codegen import AOTCPUCodegen
    from numba.pycc import CC

    ready()  # numba, and the package's declarations bound to its objects
    target.parent.mkdir(parents=True, exist_ok=True)
    cc = CC(EXTENSIONS[part].rsplit(".", 1)[1])
    cc.output_dir = str(target.parent)
    cc.output_file = target.name
    cc.verbose = verbose
    for name, entry in sorted(REGISTRY.items()):
        if part_of(name) == part:
            n_args = len(arguments(entry.signature))
            jit = entry.jit.get() if isinstance(entry.jit, Lazy) else entry.jit
            cc.export(name, entry.signature)(_forwarder(name, jit, n_args))
    stamp = source_stamp()

    def stamp_of_source():
        return stamp

    cc.export("source_stamp", "i8()")(stamp_of_source)
    cpu, features = _host()
    cc.target_cpu = cpu
    # numba's AOT code generator takes the processor's name but not its features (it leaves
    # them to the model, which may claim more than a virtual machine offers): give it the
    # host's, exactly as numba's own compilation does
    plain = AOTCPUCodegen._customize_tm_features
    AOTCPUCodegen._customize_tm_features = lambda self: features  # type: ignore[method-assign]
    try:
        cc.compile()
    finally:
        AOTCPUCodegen._customize_tm_features = plain  # type: ignore[method-assign]
    return target


def build(targets: dict[str, Path], *, verbose: bool = False) -> list[Path]:
    """Compile every entry point into the extension files ``targets`` (part -> file, every part
    of :data:`EXTENSIONS`), the parts side by side in forked processes where the machine has
    the cores; about 25 s on the 2-core machine (numba's type inference, as a first run)."""
    import multiprocessing as mp

    for module in MODULES:  # once, before the fork
        importlib.import_module(module)
    jobs = [(part, Path(targets[part]), verbose) for part in EXTENSIONS]
    if (os.cpu_count() or 1) > 1 and "fork" in mp.get_all_start_methods():
        with mp.get_context("fork").Pool(len(jobs)) as pool:
            return pool.starmap(_build_part, jobs)
    return [_build_part(*job) for job in jobs]
