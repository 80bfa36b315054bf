"""Static types: mypy with the project's ``[tool.mypy]`` settings (pyproject.toml) finds no error.

Runs in the README's test command (mypy is a test dependency); skipped where mypy is not
installed. The cache (``.mypy_cache/``) makes repeated runs take a few seconds.
"""

from __future__ import annotations

from pathlib import Path

import pytest

api = pytest.importorskip("mypy.api", reason="mypy is not installed (pip install -e '.[test]')")

ROOT = Path(__file__).resolve().parents[1]


def test_mypy_finds_no_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)  # the config's files and the cache are relative to the project
    stdout, stderr, status = api.run(["--config-file", str(ROOT / "pyproject.toml")])
    errors = [line for line in stdout.splitlines() if ": error:" in line]
    assert status == 0 and not errors, "\n".join(errors[:40]) + f"\n{stdout[-200:]}{stderr}"
