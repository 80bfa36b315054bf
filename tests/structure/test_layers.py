"""Packages in layers: no package imports one above it, at module level or inside a function
(the module graph of test_import_cycles, read with ``ast``, not executed)."""

from __future__ import annotations

from test_import_cycles import import_graph  # (tests/structure is not a package)

#: Lowest first. A package may import its own layer's and the ones below.
LAYERS: list[set[str]] = [
    {"errors", "config", "rules", "slip", "signals", "paths", "jit_cache", "jit", "aot",
     "version", "units", "canvas"},
    {"tire"},
    {"vehicle"},
    {"control"},
    {"scenarios"},
    {"faults"},      # the faults of a run: its configuration and the injection
    {"setup"},       # a configuration and a manoeuvre resolved once
    {"codegen", "fmi"},  # take controller parameters (fmi: the C as an FMU, and FMUs run)
    {"sim"},         # runs a resolved set-up
    {"plots", "save"},
    {"sweep", "replay", "sil"},
    {"tune"},
    {"figures"},
    {"reproduce", "bench"},
    {"cli", "__main__"},
    {"wheelslip"},   # the front door (__init__)
]


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def _layer() -> dict[str, int]:
    return {pkg: i for i, layer in enumerate(LAYERS) for pkg in layer}


def test_every_package_has_a_layer():
    packages = {_package(m) for m in import_graph()}
    assert packages <= set(_layer()), sorted(packages - set(_layer()))


def test_no_package_imports_one_above_it():
    layer = _layer()
    upward = sorted(
        f"{m} -> {d}" for m, deps in import_graph().items() for d in deps
        if layer[_package(d)] > layer[_package(m)]
    )
    assert not upward, "\n".join(upward)
