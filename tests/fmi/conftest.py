"""Fixtures of the FMI tests: FMUs exported once per session (default car, and the controller
configuration of a manoeuvre), and FMUs broken on purpose by editing a copy."""

from __future__ import annotations

import re
import zipfile
from collections.abc import Callable
from pathlib import Path

import pytest

pytest.importorskip("fmpy", reason="the FMI tests need FMPy (pip install fmpy)")

from wheelslip.fmi.export import build_fmu, generate_fmu, pack_fmu  # noqa: E402
from wheelslip.scenarios import get_scenario  # noqa: E402
from wheelslip.setup import controller_config_for  # noqa: E402
from wheelslip.setup.config import load_config, scenario_config  # noqa: E402


@pytest.fixture(scope="session")
def fmu(compiler, tmp_path_factory) -> Callable[..., Path]:
    """``fmu(controller, scenario=None) -> path of the .fmu`` for the default car (with the
    scenario's controller settings), built once per session; ``fmu.tree(...)`` its directory."""
    built: dict[tuple[str, str | None], Path] = {}

    def get(controller: str = "mpc-esc", scenario: str | None = None) -> Path:
        key = (controller, scenario)
        if key not in built:
            cfg = load_config()
            if scenario is not None:
                cfg = scenario_config(cfg, get_scenario(scenario))
            d = tmp_path_factory.mktemp(f"fmu-{controller}")
            generate_fmu(controller_config_for(cfg), d / "tree", controller=controller)
            build_fmu(d / "tree", cc=compiler)
            built[key] = pack_fmu(d / "tree", d / f"{controller}.fmu")
        return built[key]

    return get


def edited(src: Path, dest: Path, edit: Callable[[str, bytes], bytes | None]) -> Path:
    """A copy of the FMU ``src`` at ``dest`` with each member passed through ``edit(name, data)``
    (None drops it)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for info in zin.infolist():
            data = edit(info.filename, zin.read(info.filename))
            if data is not None:
                zout.writestr(info.filename, data)
    return dest


def edit_description(src: Path, dest: Path, pattern: str, repl: str) -> Path:
    """A copy of ``src`` whose modelDescription.xml has ``pattern`` replaced (regex)."""
    def edit(name: str, data: bytes) -> bytes:
        if name != "modelDescription.xml":
            return data
        text, n = re.subn(pattern, repl, data.decode(), flags=re.S)
        assert n, f"{pattern!r} not in the modelDescription"
        return text.encode()

    return edited(src, dest, edit)
