"""Building with the strict C99 flags, smoke tests, the Makefile, and the loader's checks."""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest

from wheelslip.codegen import (
    CFLAGS,
    TARGETS,
    build,
    build_smoke,
    compile_flags,
    generate,
    load,
    run_smoke,
)
from wheelslip.errors import CodegenError

from .conftest import scenario_controller_config


@pytest.fixture(scope="module")
def cfg():
    return scenario_controller_config("paper-tuning-manoeuvre")


def test_flags_are_the_strict_c99_set():
    for flag in ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-ffp-contract=off"):
        assert flag in CFLAGS
    assert "-DWHEELSLIP_FLOAT" in compile_flags("float")
    assert "-Wdouble-promotion" in compile_flags("float")  # no hidden double maths in float
    with pytest.raises(CodegenError, match="real: expected 'double' or 'float', got 'half'"):
        compile_flags("half")


@pytest.mark.parametrize("name", TARGETS)
def test_every_target_compiles_and_passes_its_smoke_test(compiler, cfg, tmp_path, name):
    d = generate(cfg, tmp_path, controller=name)
    for real in ("double", "float"):
        out = run_smoke(build_smoke(d, real=real, cc=compiler))
        assert out.startswith(f"wheelslip_ctrl smoke test ({name}, {real}): ok")
        assert build(d, real=real, cc=compiler).is_file()


def test_makefile_builds_and_checks(compiler, cfg, tmp_path):
    if shutil.which("make") is None:
        pytest.skip("make not on PATH")
    d = generate(cfg, tmp_path, controller="pid-smc")
    proc = subprocess.run(["make", "-s", "check", f"CC={compiler}"], cwd=d, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count(": ok,") == 2


def test_header_is_valid_cplusplus_too(compiler, cfg, tmp_path):
    cxx = shutil.which("c++") or shutil.which("g++")
    if cxx is None:
        pytest.skip("no C++ compiler")
    d = generate(cfg, tmp_path)
    (d / "use.cpp").write_text('#include "wheelslip_ctrl.h"\nint main() { wheelslip_ctrl_state s; '
                               "wheelslip_ctrl_init(&s); return 0; }\n")
    proc = subprocess.run([cxx, "-Wall", "-Werror", "-c", "use.cpp"], cwd=d, capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr


def test_compile_error_is_one_line(compiler, cfg, tmp_path):
    d = generate(cfg, tmp_path)
    src = d / "wheelslip_ctrl.c"
    src.write_text(src.read_text() + "\nint unused_function_without_prototype(void) { int x; }\n")
    with pytest.raises(CodegenError, match=r"build \(double\): .* failed: .*wheelslip_ctrl\.c"):
        build(d, cc=compiler)
    (d / "wheelslip_ctrl.h").unlink()
    with pytest.raises(CodegenError, match="wheelslip_ctrl.h is missing"):
        build(d, cc=compiler)


def test_missing_compiler(cfg, tmp_path, monkeypatch):
    monkeypatch.setattr("wheelslip.codegen.builder.find_compiler", lambda: None)
    d = generate(cfg, tmp_path)
    with pytest.raises(CodegenError, match="C compiler: expected cc, gcc or clang"):
        build(d)


def test_loader_checks_manifest_and_layout(compiler, cfg, tmp_path):
    d = generate(cfg, tmp_path / "a")
    lib = build(d, cc=compiler)
    c = load(d)
    assert (c.name, c.real, c.config) == ("mpc-esc", "double", cfg)
    assert load(build(d, real="float", cc=compiler)).real == "float"
    # a manifest of another configuration: the library is stale
    man = json.loads((d / "manifest.json").read_text())
    man["config_hash"] = "0" * 16
    stale = tmp_path / "stale"
    stale.mkdir()
    shutil.copy(lib, stale / lib.name)
    (stale / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(CodegenError, match="does not match the manifest"):
        load(stale / lib.name)
    (stale / "manifest.json").unlink()
    with pytest.raises(CodegenError, match="expected the manifest next to the library"):
        load(stale / lib.name)
    with pytest.raises(CodegenError, match="expected a compiled controller library"):
        load(tmp_path / "nothing.so")
