"""Checks of the paths a user gives, before any work is done: one rule per kind of path.

Each function raises :class:`~wheelslip.errors.PathArgumentError` naming the argument (``--out``,
``SESSION``, ...) and what was expected, so every command refuses a bad path in one line.
"""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path

from .errors import PathArgumentError


def _reason(err: OSError) -> str:
    return os.strerror(err.errno).lower() if err.errno else str(err)


def _file_above(path: Path) -> Path | None:
    """The first existing ancestor of ``path`` that is not a directory, if any."""
    for parent in path.parents:
        if parent.exists():
            return None if parent.is_dir() else parent
    return None


def _probe_writable(d: Path, arg: str, what: str) -> None:
    try:
        with tempfile.TemporaryFile(dir=d):
            pass
    except OSError as err:
        raise PathArgumentError(
            f"{arg}: expected {what}, but {d} is not writable ({_reason(err)})"
        ) from None


def output_dir(path: str | Path, arg: str = "--out") -> Path:
    """Create the output directory ``path`` (and its parents) and check it can be written."""
    p = Path(path)
    what = "a writable output directory"
    if p.exists() and not p.is_dir():
        raise PathArgumentError(f"{arg}: expected {what}, but {p} is an existing file")
    above = _file_above(p)
    if above is not None:
        raise PathArgumentError(f"{arg}: expected {what}, but {above} (in {p}) is a file")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise PathArgumentError(f"{arg}: expected {what}, cannot create {p} ({_reason(err)})"
                                ) from None
    _probe_writable(p, arg, what)
    return p


def output_file(path: str | Path, arg: str, *, may_exist: bool = True) -> Path:
    """Check that the file ``path`` can be written (its directory is created); with
    ``may_exist=False`` an existing file is refused (nothing is overwritten)."""
    p = Path(path)
    what = "a file path in a writable directory"
    if p.is_dir():
        raise PathArgumentError(f"{arg}: expected {what}, but {p} is a directory")
    if p.exists() and not may_exist:
        raise PathArgumentError(f"{arg}: expected a new file, but {p} exists (not overwritten)")
    above = _file_above(p)
    if above is not None:
        raise PathArgumentError(f"{arg}: expected {what}, but {above} (in {p}) is a file")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise PathArgumentError(f"{arg}: expected {what}, cannot create {p.parent} "
                                f"({_reason(err)})") from None
    if p.exists():
        if not os.access(p, os.R_OK | os.W_OK):
            raise PathArgumentError(f"{arg}: expected {what}, but {p} is not writable")
    else:
        _probe_writable(p.parent, arg, what)
    return p


def input_file(path: str | Path, arg: str, what: str = "a readable file") -> Path:
    """Check that ``path`` is an existing, readable file."""
    p = Path(path)
    if not p.exists():
        above = _file_above(p)
        where = f" ({above} is a file)" if above is not None else ""
        raise PathArgumentError(f"{arg}: expected {what}, but {p} does not exist{where}")
    if p.is_dir():
        raise PathArgumentError(f"{arg}: expected {what}, but {p} is a directory")
    try:
        with p.open("rb"):
            pass
    except OSError as err:
        raise PathArgumentError(f"{arg}: expected {what}, cannot read {p} ({_reason(err)})"
                                ) from None
    return p


def os_error_line(err: OSError, args: dict[str, object]) -> str:
    """One line for an OSError a command met late: names the argument (``{"--out": Path}``)
    whose path contains the failing file, else the file alone."""
    name = Path(str(err.filename)) if err.filename else None
    arg = None
    if name is not None:
        for label, val in args.items():
            if isinstance(val, Path) and (name == val or val in name.parents):
                arg = label
                break
    reason = _reason(err) if err.errno not in (None, errno.EIO) else str(err)
    where = f"{name}: " if name is not None else ""
    return f"{arg + ': ' if arg else ''}{where}{reason}"
