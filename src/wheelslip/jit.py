"""numba imported when it is first needed: the package's compiled functions are declared with
:func:`njit` and :func:`intrinsic` from here, which make the numba object on first use.

A run whose functions all come from the ahead-of-time extension (:mod:`wheelslip.aot`) never
imports numba, which took 0.3-0.4 s of every command. The first use of any declared object
(a call, an attribute, numba compiling a caller) imports numba, installs the cache's locators
(:func:`wheelslip.jit_cache.install`) and replaces every declared object bound in a module of
the package by its numba object, so that numba, which resolves a compiled function's globals
when it compiles it, only ever sees its own objects. Declarations made after that are numba's
objects at once.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import Any

from . import jit_cache

_ready = False


class Lazy:
    """A numba object made by ``make()`` on first use; calls and attributes go to it."""

    __slots__ = ("_make", "_obj")

    def __init__(self, make: Callable[[], Any]) -> None:
        self._make = make
        self._obj: Any = None

    def get(self) -> Any:
        """The numba object (numba imported and the package's declarations bound first)."""
        if self._obj is None:
            ready()
            if self._obj is None:
                self._obj = self._make()
        return self._obj

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self.get()(*args, **kwargs)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.get(), name)


def ready() -> None:
    """Import numba, install the cache's locators and bind every declaration of the package's
    loaded modules to its numba object (idempotent)."""
    global _ready
    if _ready:
        return
    _ready = True
    jit_cache.install()
    prefix = __name__.rsplit(".", 1)[0] + "."
    for name, module in list(sys.modules.items()):
        if module is None or not name.startswith(prefix):
            continue
        for attr, value in list(vars(module).items()):
            if isinstance(value, Lazy):
                setattr(module, attr, value.get())


def lazy(make: Callable[[], Any]) -> Any:
    """``make()``'s numba object, made on first use (at once if numba is in use already)."""
    return make() if _ready else Lazy(make)


def imported(module: str, name: str | None = None) -> Any:
    """Module ``module`` (or its attribute ``name``: ``imported("numba", "prange")``), imported
    on first use: for the numba and llvmlite names compiled code and intrinsics use."""

    def make() -> Any:
        mod = importlib.import_module(module)
        return mod if name is None else getattr(mod, name)

    return lazy(make)


def njit(*args: Any, **options: Any) -> Any:
    """numba's ``njit`` (``@njit`` or ``@njit(**options)``), the dispatcher made on first use."""

    def declare(fn: Callable) -> Any:
        def make() -> Any:
            from numba import njit as numba_njit

            return numba_njit(**options)(fn)

        return lazy(make)

    if args and callable(args[0]) and not options:
        return declare(args[0])
    return declare


def intrinsic(fn: Callable) -> Any:
    """numba's ``numba.extending.intrinsic`` of ``fn``, made on first use."""

    def make() -> Any:
        from numba.extending import intrinsic as numba_intrinsic

        return numba_intrinsic(fn)

    return lazy(make)
