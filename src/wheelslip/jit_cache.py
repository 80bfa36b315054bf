"""numba's on-disk cache, invalidated when any wheelslip source a function depends on changes.

numba keys a cached function on the content of its own file only: a change in a function it
calls from another module (say ``tire/fastmath.py`` under ``vehicle/dynamics.py``) would leave a
stale machine-code cache. :func:`install`, called by every module of the package that defines
cached numba functions before any is compiled or loaded, puts locators in front of numba's own
that add, for functions of this package, a digest of every package module the function's module
imports, directly or not (found by reading the ``import`` statements), to the source stamp.
Other packages' functions are unaffected.
"""

from __future__ import annotations

import hashlib
import re
from functools import cache
from pathlib import Path
from typing import Any

PKG_DIR = Path(__file__).resolve().parent
PKG = PKG_DIR.name

#: numba options of a private helper that only compiled code calls: no Python or C wrapper (both
#: are compiled and cached with each function otherwise; the first run compiles fewer, smaller
#: modules). Calling such a function from Python crashes the interpreter: private names only.
INNER: dict[str, Any] = {"no_cpython_wrapper": True, "no_cfunc_wrapper": True}

#: numba option of a function that allocates no array (the plant's and the loop's hot path):
#: compiled without numba's reference counting (NRT). With it, each array argument and each
#: view (``p4[i]``, ``par[a:b]``) costs an atomic increment and decrement, calls into
#: NRT_incref/NRT_decref that LLVM cannot remove: they took a third of the plant's time
#: (perf; 5.6 -> 3.7 us per 5 ms period without them, bit-identical results). Views still work;
#: allocating (``np.empty``) does not compile. The arrays must be owned by the caller.
NO_NRT: dict[str, Any] = {"_nrt": False}


def _module_file(parts: list[str]) -> Path | None:
    """The file of module ``wheelslip.<parts>`` (a package's ``__init__.py``), or None."""
    base = PKG_DIR.joinpath(*parts)
    if base.is_dir() and (base / "__init__.py").is_file():
        return base / "__init__.py"
    f = base.with_suffix(".py")
    return f if f.is_file() else None


#: An import statement at the start of a line: ``from <dots><module> import <names>`` (names
#: in parentheses may span lines) or ``import <names>``.
_IMPORT = re.compile(
    r"^[ \t]*(?:from[ \t]+(\.*)([\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n]*)|import[ \t]+([^\n]*))",
    re.MULTILINE,
)


def _names(text: str) -> list[str]:
    """The imported names of ``a as b, c`` or ``(a,  # note\n b)``."""
    text = re.sub(r"#[^\n]*", "", text).strip("() \t\n")
    return [part.split()[0] for part in text.split(",") if part.strip()]


@cache
def _imports(path: Path) -> tuple[Path, ...]:
    """The package modules ``path`` imports (one level), at module level or in a function.

    Read with a regular expression, not ``ast``: parsing the ~35 modules under the compiled
    functions took 0.15-0.4 s of every process's start, and a line that only looks like an
    import (in a docstring) at worst adds a dependency."""
    here = list(path.relative_to(PKG_DIR).parts[:-1])  # the package the module is in
    try:
        src = path.read_text()
    except OSError:
        return ()
    targets: list[list[str]] = []
    for m in _IMPORT.finditer(src):
        dots, module, names, plain = m.groups()
        if plain is not None:
            targets += [n.split(".")[1:] for n in _names(plain) if n.split(".")[0] == PKG]
            continue
        parts = module.split(".") if module else []
        if dots:
            mod = here[: len(here) - (len(dots) - 1)] + parts
        elif parts and parts[0] == PKG:
            mod = parts[1:]
        else:
            continue
        targets.append(mod)
        targets += [mod + [n] for n in _names(names)]  # ``from . import dynamics``
    found = {f for t in targets if (f := _module_file(t)) is not None and f != path}
    return tuple(sorted(found))


@cache
def dependency_digest(py_file: str) -> str:
    """SHA-256 of ``py_file`` and every package module it imports, transitively."""
    start = Path(py_file).resolve()
    seen = {start}
    todo = [start]
    while todo:
        for dep in _imports(todo.pop()):
            if dep not in seen:
                seen.add(dep)
                todo.append(dep)
    h = hashlib.sha256()
    for f in sorted(seen):
        h.update(_file_digest(f))
    return h.hexdigest()


@cache
def _file_digest(path: Path) -> bytes:
    return hashlib.sha256(str(path.relative_to(PKG_DIR)).encode() + path.read_bytes()).digest()


def _in_package(py_file: str) -> bool:
    try:
        Path(py_file).resolve().relative_to(PKG_DIR)
    except ValueError:
        return False
    return py_file.endswith(".py")


def _with_dependencies(base: type) -> type:
    """A subclass of numba locator ``base`` for this package's functions, stamping dependencies."""

    def from_function(cls, py_func, py_file):
        if not _in_package(py_file):
            return None
        return base.from_function.__func__(cls, py_func, py_file)

    def get_source_stamp(self):
        return (base.get_source_stamp(self), dependency_digest(self._py_file))

    return type(f"Wheelslip{base.__name__}", (base,), {
        "from_function": classmethod(from_function), "get_source_stamp": get_source_stamp,
    })


_installed = False


def install() -> None:
    """Put the dependency-stamping locators first in numba's list (idempotent)."""
    global _installed
    if _installed:
        return
    from numba.core import caching

    def cls(name: str) -> Any:  # public names since numba 0.60, private before
        return getattr(caching, name, None) or getattr(caching, "_" + name)

    impl = cls("CacheImpl")
    ours = [_with_dependencies(cls(n)) for n in ("UserProvidedCacheLocator",
                                                 "InTreeCacheLocator", "UserWideCacheLocator")]
    impl._locator_classes = ours + list(impl._locator_classes)
    _installed = True
