"""The controller name of an FMU, ``fmu:PATH.fmu`` or ``fmu:PATH.fmu?map=MAP.toml``, parsed in
this one place: every command (simulate, sweep, replay, sil) and :func:`wheelslip.make_controller`
takes it where they take ``mpc-esc``. The map names the FMU's variables for wheelslip's channels
(:mod:`.channel_map`); a wheelslip FMU needs none."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from ..errors import FmuError

PREFIX = "fmu:"
MAP_KEY = "?map="


@dataclass(frozen=True)
class FmuSpec:
    """An FMU controller: the ``.fmu`` file and its channel map (None: the FMU's own names)."""

    path: Path
    map: Path | None = None

    @property
    def name(self) -> str:
        """The controller name this spec parses from."""
        return f"{PREFIX}{self.path}" + ("" if self.map is None else f"{MAP_KEY}{self.map}")


def is_fmu(name: str) -> bool:
    """Whether controller ``name`` names an FMU."""
    return isinstance(name, str) and name.startswith(PREFIX)


def parse(name: str) -> FmuSpec:
    """``fmu:PATH[?map=MAP]`` -> FmuSpec (paths as written); FmuError on anything else."""
    if not is_fmu(name):
        raise FmuError(f"controller: expected fmu:PATH.fmu, got {name!r}")
    body = name[len(PREFIX):]
    path, _, cmap = body.partition(MAP_KEY)
    if not path:
        raise FmuError(f"controller {name!r}: expected fmu:PATH.fmu (the path is empty)")
    return FmuSpec(Path(path), Path(cmap) if cmap else None)


def with_map(name: str, cmap: str | Path | None) -> str:
    """``name`` with the channel map ``cmap`` (``--map``); FmuError if it already has another."""
    if cmap is None:
        return name
    spec = parse(name)
    if spec.map is not None and spec.map != Path(cmap):
        raise FmuError(f"--map {cmap}: the controller {name!r} names another map")
    return FmuSpec(spec.path, Path(cmap)).name


def resolve_name(name: str, base_dir: str | Path, default_map: str | Path | None = None) -> str:
    """``name`` with its paths made absolute against ``base_dir`` and ``default_map`` used when it
    names no map (a sweep file's ``map``); other controller names unchanged."""
    if not is_fmu(name):
        return name
    spec = parse(name)
    cmap = spec.map if spec.map is not None else (
        Path(default_map) if default_map is not None else None)
    base = Path(base_dir)
    absolute = (lambda p: p if p.is_absolute() else (base / p).resolve())  # noqa: E731
    return FmuSpec(absolute(spec.path), None if cmap is None else absolute(cmap)).name


def digest(name: str) -> str:
    """SHA-256 of the FMU file and of its map (what a sweep's run key needs beyond the name);
    a file that cannot be read counts as empty (the run then fails with its own message)."""
    spec = parse(name)
    h = hashlib.sha256()
    for p in (spec.path, spec.map):
        if p is not None:
            try:
                h.update(p.read_bytes())
            except OSError:
                pass
        h.update(b"\0")
    return h.hexdigest()
