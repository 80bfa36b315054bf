"""C99 export of the slip-control stack: :func:`generate` (the controller translated from the
Python step functions by :mod:`.translate`, Jinja2 templates for the glue), :func:`build`
(system C compiler), :func:`load` (ctypes, a controller with the Python interface), and
:func:`export_c` behind ``wheelslip export-c``. See ``docs/codegen.md``."""

from .builder import build, build_smoke, compile_flags, find_compiler, run_smoke
from .export import c_step_ns, c_step_ns_figure, export_c
from .generate import CFLAGS, FLOAT_FLAGS, TARGETS, generate
from .loader import CController, load
from .translate import TranslationError

__all__ = [
    "CFLAGS",
    "FLOAT_FLAGS",
    "TARGETS",
    "CController",
    "TranslationError",
    "build",
    "build_smoke",
    "c_step_ns",
    "c_step_ns_figure",
    "compile_flags",
    "export_c",
    "find_compiler",
    "generate",
    "load",
    "run_smoke",
]
