"""The exported C controller as the simulator's controller: generated, compiled (double build)
and cached on disk, so the compiled loop (:mod:`.compiled`) runs the same code as the ECU.

The simulator's library is the run-time-parameter build of the C
(:func:`wheelslip.codegen.generate.generate_runtime`): the translated code of the export, with
every constant that is not structural read from a parameter struct at the end of the state,
which each run fills from the parameters the run resolved
(:class:`~wheelslip.control.stack.ControllerParams`, as the rows of the export's ``#define``
constants). One library thus serves every configuration of a controller *structure* (the
controller's blocks, the MPC's delay-line and preview lengths, the parameter struct's layout), so
a sweep of many cars or a tuning of many candidates builds a library or two and sets the
parameters per run. The cache key is that structure, the compiler and its flags,
and the contents of every source the generated C depends on (:mod:`wheelslip.codegen` with its
templates, :mod:`wheelslip.control`, :mod:`wheelslip.slip`, :mod:`wheelslip.signals`): editing
any of them builds a new library. The cache directory is ``$WHEELSLIP_CACHE_DIR/c-controller``
(default ``~/.cache/wheelslip``).
"""

from __future__ import annotations

import hashlib
import os
from functools import lru_cache
from pathlib import Path

from ..codegen.builder import build_runtime, compile_flags, find_compiler
from ..codegen.generate import RuntimeBuild, RuntimeParams, runtime_build
from ..codegen.loader import BoundController, CController, load
from ..codegen.multi import LIB_NAME as MULTI_LIB
from ..codegen.multi import MultiLayout, build_library
from ..control.stack import ControllerParams

__all__ = ["BoundController", "cache_root", "cached_controller", "cached_multi", "find_compiler",
           "sources_digest", "structure_key"]

_PKG = Path(__file__).resolve().parents[1]
#: Sources the generated controller depends on (files or directories of the package).
SOURCES = ("codegen", "control", "slip.py", "signals.py")


def cache_root() -> Path:
    """Root of wheelslip's on-disk caches: ``$WHEELSLIP_CACHE_DIR``, else ``$XDG_CACHE_HOME``
    or ``~/.cache``, then ``wheelslip``."""
    env = os.environ.get("WHEELSLIP_CACHE_DIR")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "wheelslip"


@lru_cache(maxsize=1)
def sources_digest() -> str:
    """SHA-256 of the contents of :data:`SOURCES` (read once per process)."""
    h = hashlib.sha256()
    for name in SOURCES:
        p = _PKG / name
        files = sorted(q for q in p.rglob("*") if q.is_file() and "__pycache__" not in q.parts
                       ) if p.is_dir() else [p]
        for f in files:
            h.update(str(f.relative_to(_PKG)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def stamp(compiler: str) -> tuple[str, ...]:
    """What a library depends on besides its structure: ``compiler``, the double build's flags
    and :func:`sources_digest`."""
    return (compiler, " ".join(compile_flags("double")), sources_digest())


def structure_key(rp: RuntimeParams, compiler: str) -> str:
    """Cache key of the run-time-parameter library of ``rp``'s structure built by ``compiler``."""
    return rp.cache_key(stamp(compiler))


_loaded: dict[str, CController] = {}
#: (compiled parameters, compiler) -> the run-time build (a run of parameters seen before,
#: which :func:`wheelslip.setup.resolve` hands out again for a configuration seen before,
#: skips the rows)
_builds: dict[tuple[ControllerParams, str], RuntimeBuild] = {}
#: Libraries built by this process (a count for the cold start's report and the tests).
built: list[str] = []


def cached_multi(layout: MultiLayout, header_from: BoundController) -> Path | None:
    """The coordinator library (:mod:`wheelslip.codegen.multi`) of a multi-motor car's
    ``layout`` from the disk cache, built if missing with the controllers' header of
    ``header_from`` (any motor's library); None without a C compiler. CodegenError for a
    failed build."""
    compiler = find_compiler()
    if compiler is None:
        return None
    dest = cache_root() / "c-multi" / layout.key(stamp(compiler))
    lib = dest / MULTI_LIB
    if not (dest / "manifest.json").is_file():
        build_library(layout, header_from.library.library.parent, dest, compiler)
        built.append(dest.name)
    return lib


def cached_controller(cp: ControllerParams, *, build_missing: bool = True
                      ) -> BoundController | None:
    """The compiled controller of the resolved ``cp``: the library of its structure from the
    process or disk cache, built if it is missing and ``build_missing``, bound to ``cp``'s
    parameters; None if there is no C compiler (or nothing cached and ``build_missing`` is
    False). CodegenError for parameters the C export refuses or a failed build."""
    compiler = find_compiler()
    if compiler is None:
        return None
    memo = (cp, compiler)
    rb = _builds.get(memo)
    if rb is None:
        if len(_builds) >= 256:
            _builds.clear()
        rb = _builds[memo] = runtime_build(cp, stamp(compiler))
    lib = _loaded.get(rb.key)
    if lib is None:
        dest = cache_root() / "c-controller" / rb.key
        if not (dest / "manifest.json").is_file():
            if not build_missing:
                return None
            build_runtime(rb, dest, compiler)
            built.append(rb.key)
        lib = load(dest, real="double")
        _loaded[rb.key] = lib
    return BoundController(lib, rb.params)
