"""Shared pytest configuration."""

import os
import sys
from pathlib import Path

import pytest

# The suite starts many Python processes (the CLI, the SIL's ECU, tuning sessions killed and
# resumed). Where PYTHONDONTWRITEBYTECODE is set (the CI machine sets it), each compiled the
# project's modules from source again, ~0.4 s a process; here they are cached as Python
# caches them by default (in the checkout's __pycache__ folders, which git ignores).
sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)

#: Where MFeval's public sample .tir files may be (outside the repository, never copied into it):
#: $WHEELSLIP_SHARED_TIRES, the checkout's sibling ``shared/tires``, or the workplace's copy.
_CANDIDATES = [
    os.environ.get("WHEELSLIP_SHARED_TIRES", ""),
    str(Path(__file__).resolve().parents[2] / "shared" / "tires"),
    "/work/shared/tires",
]
SHARED_TIRES = next((Path(p) for p in _CANDIDATES if p and Path(p).is_dir()), Path(_CANDIDATES[1]))


@pytest.fixture(scope="session")
def shared_tires() -> Path:
    """Directory of MFeval's public sample .tir files; skip if absent."""
    if not SHARED_TIRES.is_dir():
        pytest.skip(f"{SHARED_TIRES} not present")
    return SHARED_TIRES


@pytest.fixture(scope="session")
def compiler() -> str:
    """The C compiler of the C export and the FMU tests; skip without one."""
    from wheelslip.codegen import find_compiler

    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler: the export needs cc, gcc or clang on PATH (or $CC)")
    return cc
