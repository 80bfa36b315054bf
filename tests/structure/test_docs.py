"""The docs describe the product as it is: a short front door, no development-round history
(that is CHANGELOG.md's, by version), no link to a file that is not there."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: A reference to a development round rather than to the product.
ROUND = re.compile(r"\b(session|issues?|pass) [0-9]+\b|\b(second|third) pass\b", re.IGNORECASE)


def _texts():
    for pattern in ("README.md", "docs/*.md", "examples/*", "src/wheelslip/**/*.py",
                    "tests/**/*.py"):
        for p in ROOT.glob(pattern):
            if p.is_file() and p.suffix in (".md", ".py", ".toml") and p.name != "test_docs.py":
                yield p


def test_the_readme_is_a_front_door():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 120
    assert max(len(x) for x in lines) <= 120


def test_no_development_round_is_named():
    hits = [f"{p.relative_to(ROOT)}:{i}: {line.strip()[:80]}"
            for p in _texts() for i, line in enumerate(p.read_text().splitlines(), 1)
            if ROUND.search(line)]
    assert not hits, "\n".join(hits)


def test_the_docs_link_only_to_files_that_exist():
    link = re.compile(r"\]\(([^)#:\s]+)\)")  # a path has no spaces (a formula has)
    missing = [f"{p.relative_to(ROOT)} -> {target}"
               for p in [ROOT / "README.md", *ROOT.glob("docs/*.md")]
               for target in link.findall(p.read_text())
               if not (p.parent / target).exists()]
    assert not missing, "\n".join(missing)


def test_the_configuration_table_is_the_code_s():
    """docs/configuration.md is generated from the pydantic fields (its first lines say how)."""
    from wheelslip.control.config_doc import markdown

    assert (ROOT / "docs" / "configuration.md").read_text() == markdown(), (
        "docs/configuration.md is stale: python -m wheelslip.control.config_doc "
        "docs/configuration.md"
    )
