"""Building: compile generated sources with the system C compiler (``$CC``, else ``cc``, ``gcc``,
``clang`` from PATH) and the flags of :data:`.generate.CFLAGS`; no build system needed (the
generated Makefile does the same for users)."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path

from ..errors import CodegenError
from .generate import CFLAGS, FLOAT_FLAGS, LIB_NAMES, SANITIZE_FLAGS, SHARED_FLAGS, RuntimeBuild

REALS = ("double", "float")


def find_compiler() -> str | None:
    """Path of the C compiler to use, or None if there is none."""
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand:
            path = shutil.which(cand)
            if path:
                return path
    return None


def compile_flags(real: str = "double") -> list[str]:
    """The compiler flags of a build with ``real`` = ``double`` or ``float``."""
    if real not in REALS:
        raise CodegenError(f"real: expected 'double' or 'float', got {real!r}")
    return [*CFLAGS, *(FLOAT_FLAGS if real == "float" else ())]


def compile_in(args: list[str], cwd: Path, what: str, cc: str | None,
               needs: tuple[str, ...] = ("wheelslip_ctrl.c", "wheelslip_ctrl.h")) -> None:
    """Run the compiler (``cc`` or :func:`find_compiler`'s) with ``args`` in ``cwd``, which must
    hold the files ``needs`` (the generated controller); CodegenError naming ``what`` with the
    first lines of the compiler's complaint if it fails."""
    compiler = cc or find_compiler()
    if compiler is None:
        raise CodegenError("C compiler: expected cc, gcc or clang on PATH (or $CC), found none")
    for name in needs:
        if not (cwd / name).is_file():
            raise CodegenError(f"{cwd}: expected generated sources, {name} is missing")
    cmd = [compiler, *args]
    try:
        proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as err:
        raise CodegenError(f"{what}: running {compiler} failed: {err}") from None
    if proc.returncode != 0:
        first = (proc.stderr or proc.stdout).strip().splitlines()[:3]
        raise CodegenError(f"{what}: {' '.join(cmd)} failed: {' | '.join(first)}")


def build(src_dir: str | Path, *, real: str = "double", cc: str | None = None) -> Path:
    """Compile the shared library (controller + timing helper) in ``src_dir``; returns its path.

    ``real`` selects the double (default) or float build (``-DWHEELSLIP_FLOAT``).
    """
    src = Path(src_dir)
    flags = compile_flags(real)  # rejects any other real
    lib = LIB_NAMES[real]
    compile_in([*flags, *SHARED_FLAGS, "-o", lib, "wheelslip_ctrl.c", "wheelslip_bench.c", "-lm"],
             src, f"build ({real})", cc)
    return src / lib


def build_runtime(rb: RuntimeBuild, dest: Path, cc: str) -> None:
    """Write and compile (double) the run-time-parameter library ``rb`` into ``dest``
    (:func:`build_atomically`)."""

    def fill(tmp: Path) -> None:
        rb.write(tmp)
        build(tmp, real="double", cc=cc)

    build_atomically(dest, fill)


def build_atomically(dest: Path, fill: Callable[[Path], None]) -> None:
    """A cached build into ``dest``: ``fill`` writes and compiles it (its ``manifest.json``
    included) in a new directory beside ``dest``, which is then renamed into place (another
    process may have won the race: its build stays)."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}-", dir=dest.parent))
    try:
        fill(tmp)
        try:
            os.rename(tmp, dest)
        except OSError:
            if not (dest / "manifest.json").is_file():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def build_smoke(src_dir: str | Path, *, real: str = "double", cc: str | None = None) -> Path:
    """Compile the ``main.c`` smoke test in ``src_dir``; returns the executable's path."""
    src = Path(src_dir)
    exe = "smoke" if real == "double" else "smoke_float"
    compile_in([*compile_flags(real), "-o", exe, "main.c", "wheelslip_ctrl.c", "-lm"], src,
               f"smoke test build ({real})", cc)
    return src / exe


def build_fuzz(src_dir: str | Path, *, real: str = "double", sanitize: bool = True,
               cc: str | None = None) -> Path:
    """Compile the ``fuzz.c`` hostile-input test in ``src_dir`` (with AddressSanitizer and
    UBSan unless ``sanitize`` is false); returns the executable's path."""
    src = Path(src_dir)
    exe = "fuzz" if real == "double" else "fuzz_float"
    san = list(SANITIZE_FLAGS) if sanitize else []
    compile_in([*compile_flags(real), *san, "-o", exe, "fuzz.c", "wheelslip_ctrl.c", "-lm"], src,
               f"fuzz test build ({real})", cc)
    return src / exe


def run_smoke(exe: str | Path) -> str:
    """Run a smoke-test executable; returns its output line, CodegenError if a check fails."""
    try:
        proc = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as err:
        raise CodegenError(f"smoke test {exe}: could not run: {err}") from None
    if proc.returncode != 0:
        raise CodegenError(f"smoke test {exe}: failed: {' | '.join(proc.stdout.splitlines())}")
    return proc.stdout.strip()
