"""The exported C controller as the simulator's controller: generated, compiled (double build)
and cached on disk, so the compiled loop (:mod:`.compiled`) runs the same code as the ECU.

A library is found by a key of the controller name, its configuration hash, the compiler and the
contents of every source the generated C depends on (:mod:`wheelslip.codegen` with its templates,
:mod:`wheelslip.control`, :mod:`wheelslip.slip`): editing any of them builds a new library. The
cache directory is ``$WHEELSLIP_CACHE_DIR/c-controller`` (default ``~/.cache/wheelslip``).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from functools import lru_cache
from pathlib import Path

from ..codegen.builder import build, compile_flags, find_compiler
from ..codegen.generate import generate
from ..codegen.loader import CController, load
from ..config import config_hash
from ..control.config import ControllerConfig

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


def library_key(name: str, cfg: ControllerConfig, compiler: str) -> str:
    """Cache key of the double build of controller ``name`` for ``cfg``."""
    h = hashlib.sha256()
    for part in (name, config_hash(cfg), compiler, " ".join(compile_flags("double")),
                 sources_digest()):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:24]


_loaded: dict[str, CController] = {}


def cached_controller(name: str, cfg: ControllerConfig, *, build_missing: bool = True
                      ) -> CController | None:
    """The compiled controller ``name`` for ``cfg`` from the process or disk cache, built if it
    is missing and ``build_missing``; None if there is no C compiler (or nothing cached and
    ``build_missing`` is False). The object is shared (the compiled loop gives each run its own
    structs, see :class:`wheelslip.sim.compiled.ControllerSetup`)."""
    compiler = find_compiler()
    if compiler is None:
        return None
    key = library_key(name, cfg, compiler)
    ctrl = _loaded.get(key)
    if ctrl is not None:
        return ctrl
    dest = cache_root() / "c-controller" / key
    if not (dest / "manifest.json").is_file():
        if not build_missing:
            return None
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{key}-", dir=dest.parent))
        try:
            generate(cfg, tmp, controller=name)
            build(tmp, real="double", cc=compiler)
            try:
                os.rename(tmp, dest)  # atomic; another process may have won the race
            except OSError:
                if not (dest / "manifest.json").is_file():
                    raise
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
    ctrl = load(dest, real="double")
    _loaded[key] = ctrl
    return ctrl
