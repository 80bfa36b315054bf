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
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from . import jit_cache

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
    """This processor's LLVM name and features: the extension is built for it, as numba's own
    compilation is (vector instructions), and is not used on another."""
    import llvmlite.binding as ll

    return ll.get_host_cpu_name(), ll.get_host_cpu_features().flatten()


def source_stamp() -> int:
    """A 60-bit digest of the source of every module in :data:`MODULES`, their package imports,
    this module and the processor (:func:`_host`): what the extension was built from and for
    (its ``source_stamp()``)."""
    h = hashlib.sha256(" ".join(_host()).encode())
    for name in (*MODULES, __name__):
        rel = Path(*name.split(".")[1:]).with_suffix(".py")
        h.update(jit_cache.dependency_digest(str(jit_cache.PKG_DIR / rel)).encode())
    return int(h.hexdigest()[:15], 16)


def part_of(name: str) -> str:
    """The part (:data:`EXTENSIONS`) that holds entry point ``name``."""
    return "mf6" if name.endswith("_mf6") else "common"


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


def _checker(arg_types: tuple) -> Callable[[tuple], bool]:
    """A test that a call's arguments have exactly the numba types ``arg_types``, in
    what the extension reads: dtype, dimensions, C order and, for a written array, writability."""
    from numba.core import types as T

    def one(ty: Any) -> Callable[[Any], bool]:
        if isinstance(ty, T.Array):
            if ty.layout != "C":
                raise TypeError(f"ahead-of-time signature: {ty} is not C-ordered")
            dtype, ndim, writable = np.dtype(str(ty.dtype)), ty.ndim, ty.mutable

            def array(a: Any) -> bool:
                return (type(a) is np.ndarray and a.dtype == dtype and a.ndim == ndim
                        and a.flags.c_contiguous and a.flags.aligned
                        and (not writable or a.flags.writeable))
            return array
        if isinstance(ty, T.BaseTuple):
            parts = [one(t) for t in ty.types]  # type: ignore[attr-defined]
            return lambda a: (type(a) is tuple and len(a) == len(parts)
                              and all(f(x) for f, x in zip(parts, a, strict=True)))
        if isinstance(ty, T.Boolean):
            return lambda a: isinstance(a, bool | np.bool_)
        # the scalars numba types as int64 and float64 (a float32 or int32 would be another
        # compilation, with other numbers)
        if ty == T.int64:
            return lambda a: isinstance(a, int | np.int64) and not isinstance(a, bool)
        if ty == T.float64:
            return lambda a: isinstance(a, float)  # np.float64 is a float
        raise TypeError(f"ahead-of-time signature: unsupported argument type {ty}")

    checks = [one(t) for t in arg_types]
    n = len(checks)
    return lambda args: len(args) == n and all(f(a) for f, a in zip(checks, args, strict=True))


class AheadOfTime:
    """A numba function called from Python, run from the extension when it can be (see the
    module's docstring). ``jit`` is the dispatcher, ``signature`` numba's signature string."""

    __slots__ = ("name", "jit", "signature", "_fn", "_check")

    def __init__(self, name: str, jit: Any, signature: str) -> None:
        self.name, self.jit, self.signature = name, jit, signature
        self._fn: Any = None
        self._check: Callable[[tuple], bool] | None = None

    def __call__(self, *args: Any) -> Any:
        fn = self._fn
        if fn is None:
            ext = extension(part_of(self.name))
            fn = self._fn = getattr(ext, self.name, False) if ext is not None else False
            if fn is not False:
                from numba.core import sigutils

                self._check = _checker(sigutils.normalize_signature(self.signature)[0])
        if fn is not False and self._check(args):  # type: ignore[misc]
            return fn(*args)
        return self.jit(*args)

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
    from numba.core import sigutils
    from numba.core.codegen import AOTCPUCodegen
    from numba.pycc import CC

    for module in MODULES:
        importlib.import_module(module)
    target.parent.mkdir(parents=True, exist_ok=True)
    cc = CC(EXTENSIONS[part].rsplit(".", 1)[1])
    cc.output_dir = str(target.parent)
    cc.output_file = target.name
    cc.verbose = verbose
    for name, entry in sorted(REGISTRY.items()):
        if part_of(name) == part:
            n_args = len(sigutils.normalize_signature(entry.signature)[0])
            cc.export(name, entry.signature)(_forwarder(name, entry.jit, n_args))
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
