"""numba's cache follows every package module a compiled function imports (jit_cache.py)."""

from __future__ import annotations

from pathlib import Path

from wheelslip import jit_cache
from wheelslip.vehicle import dynamics

PKG = jit_cache.PKG_DIR


def closure(rel: str) -> set[str]:
    seen, todo = set(), [PKG / rel]
    while todo:
        for dep in jit_cache._imports(todo.pop()):
            if dep not in seen:
                seen.add(dep)
                todo.append(dep)
    return {str(p.relative_to(PKG)) for p in seen}


def test_the_closure_reaches_modules_imported_indirectly():
    deps = closure("vehicle/dynamics.py")
    assert {"tire/kernel.py", "tire/fastmath.py", "tire/coefficients.py", "vehicle/road.py",
            "slip.py"} <= deps
    assert "cli.py" not in deps and "sim/runner.py" not in deps
    assert {"vehicle/dynamics.py", "vehicle/sensors.py", "codegen/loader.py"} - closure(
        "sim/compiled.py") == {"codegen/loader.py"}
    assert "control/stack.py" not in closure("sim/compiled.py")  # the loop holds no controller


def test_wheelslip_functions_are_stamped_with_their_dependencies():
    loc = dynamics.rhs_outputs._cache._impl._locator
    assert type(loc).__name__.startswith("Wheelslip")
    own, deps = loc.get_source_stamp()
    assert deps == jit_cache.dependency_digest(dynamics.__file__)


def test_editing_a_dependency_changes_the_stamp(monkeypatch):
    before = jit_cache.dependency_digest(dynamics.__file__)
    real = jit_cache._file_digest.__wrapped__
    fastmath = PKG / "tire" / "fastmath.py"

    def edited(path: Path) -> bytes:
        return real(path) + (b"edit" if path == fastmath else b"")

    monkeypatch.setattr(jit_cache, "_file_digest", edited)
    jit_cache.dependency_digest.cache_clear()
    try:
        assert jit_cache.dependency_digest(dynamics.__file__) != before
    finally:
        jit_cache.dependency_digest.cache_clear()


def test_other_packages_keep_numbas_locators(tmp_path):
    assert not jit_cache._in_package(str(tmp_path / "mod.py"))
    assert jit_cache._in_package(dynamics.__file__)


def test_the_hot_path_is_compiled_without_reference_counting():
    """Every compiled function of a closed-loop period runs without numba's reference counting
    (jit_cache.NO_NRT: its atomic increments took a third of the plant's time); the functions
    that allocate (the loop's set-up) stay outside it."""
    from wheelslip.sim import compiled
    from wheelslip.tire import kernel
    from wheelslip.vehicle import driveline, integrate, road, sensors

    hot = [*compiled._LOOPS, compiled.driver_step, compiled.pedal_to_torque,
           integrate.INTEGRATE_MF52, integrate.INTEGRATE_MF6, dynamics.rhs_v,
           dynamics.input_rates, dynamics.deflection_ratios, dynamics.iso_slip_scalar,
           driveline.lsd_torques, driveline.motor_torques, road.road_mu, sensors.sample_into,
           sensors.front_axle_speed, kernel._mf, kernel.low_speed_forces_v,
           kernel.effective_rolling_radius_v, kernel.transient_slip_rates_v,
           kernel.rolling_resistance_moment_v]
    for f in hot:
        assert f.targetoptions.get("_nrt") is False, f.py_func.__qualname__
    assert dynamics.tire_rows.targetoptions.get("_nrt", True) is not False  # allocates


def _imports_by_ast(path: Path) -> set[Path]:
    """The package modules ``path`` imports, read with ``ast`` (the oracle of the regex)."""
    import ast

    here = list(path.relative_to(PKG).parts[:-1])
    targets = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            names = node.module.split(".") if node.module else []
            if node.level:
                mod = here[: len(here) - (node.level - 1)] + names
            elif names and names[0] == jit_cache.PKG:
                mod = names[1:]
            else:
                continue
            targets += [mod] + [mod + [a.name] for a in node.names]
        elif isinstance(node, ast.Import):
            targets += [a.name.split(".")[1:] for a in node.names
                        if a.name.split(".")[0] == jit_cache.PKG]
    return {f for t in targets if (f := jit_cache._module_file(t)) is not None and f != path}


def test_the_import_scan_finds_what_python_parses():
    # every module of the package: the regular expression finds each package import ast finds
    # (and at most a few more, from docstring lines that read like imports)
    extra = {}
    for path in sorted(PKG.rglob("*.py")):
        found = set(jit_cache._imports(path))
        assert _imports_by_ast(path) <= found, path
        if found - _imports_by_ast(path):
            extra[path.name] = found - _imports_by_ast(path)
    assert len(extra) <= 3, extra
