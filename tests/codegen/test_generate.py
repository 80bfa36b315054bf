"""Generation without a compiler: constants equal compile_params bit for bit, layout covers the
Python state, manifest, C99 restrictions (no heap, no recursion, no mutable globals), errors."""

from __future__ import annotations

import dataclasses
import json
import re

import pytest

from wheelslip import __version__
from wheelslip.codegen import TARGETS, generate
from wheelslip.codegen.generate import c_real, check_state_layout, target_for
from wheelslip.codegen.layout import (
    INPUT_FIELDS,
    OUTPUT_FIELDS,
    SETTER_FIELDS,
    STATE_FIELDS,
    struct_sizes,
)
from wheelslip.config import config_hash
from wheelslip.control.config import controller_config, update_config
from wheelslip.control.stack import StackState, compile_params
from wheelslip.errors import CodegenError
from wheelslip.signals import Measurement

from .conftest import scenario_controller_config

DEFINE = re.compile(r"^#define (WSC_\w+) (\(-WS_C\((\S+)\)\)|WS_C\((\S+)\)|(-?\d+)) ", re.M)


def parse_constants(c_source: str) -> dict[str, float | int]:
    out: dict[str, float | int] = {}
    for m in DEFINE.finditer(c_source):
        name, _, neg, pos, integer = m.groups()
        out[name] = int(integer) if integer is not None else (-float(neg) if neg else float(pos))
    return out


@pytest.fixture(scope="module")
def cfg():
    return scenario_controller_config("paper-tuning-manoeuvre")


@pytest.mark.parametrize("name", TARGETS)
def test_constants_are_the_compiled_parameters_bit_for_bit(cfg, tmp_path, name):
    d = generate(cfg, tmp_path, controller=name)
    consts = parse_constants((d / "wheelslip_ctrl.c").read_text())
    p = compile_params(cfg, name)
    assert consts["WSC_TS"] == p.sup.Ts
    assert consts["WSC_DU_MAX"] == p.sup.du_max
    assert consts["WSC_TORQUE_MIN"] == p.sup.torque_min < 0.0
    assert consts["WSC_HOLD_SAMPLES"] == p.sup.hold_samples
    assert (consts["WSC_A_KAPPA"], consts["WSC_A_0"]) == (p.a_kappa, p.a_0)
    if p.use_mpc:
        assert [consts[f"WSC_MPC_K{i}"] for i in range(5)] == [
            p.mpc.k0, p.mpc.k1, p.mpc.k2, p.mpc.k3, p.mpc.k4
        ]
        assert "WSC_PID_KP" not in consts
    else:
        assert consts["WSC_PID_KI"] == p.pid.ki and "WSC_MPC_K0" not in consts
    if name == "mpc-esc":
        e = p.esc
        assert [consts[f"WSC_ESC_{k}"] for k in ("B0", "B1", "B2", "A1", "A2", "DPHASE")] == [
            e.b0, e.b1, e.b2, e.a1, e.a2, e.dphase
        ]
    if name == "pid-smc":
        assert consts["WSC_SMC_PI_OVER_ALPHA"] == p.smc.pi_over_alpha
    # the manifest lists exactly the constants of the source
    man = json.loads((d / "manifest.json").read_text())
    assert man["parameters"] == consts


def test_manifest(cfg, tmp_path):
    d = generate(cfg, tmp_path, controller="mpc-esc", source={"config_file": "car.toml"})
    man = json.loads((d / "manifest.json").read_text())
    assert man["config_hash"] == config_hash(cfg)
    assert man["wheelslip_version"] == __version__
    assert man["controller"] == "mpc-esc"
    assert man["source"] == {"config_file": "car.toml"}
    assert controller_config(man["config"]) == cfg
    assert man["sizes"]["wheels"] == 4 and man["sizes"]["mpc_gain"] == 5
    assert man["sizes"]["bytes"]["double"] == struct_sizes("double")
    assert man["sizes"]["bytes"]["float"]["inputs"] == 4 * 12  # 4 wheel speeds + 8 scalars
    assert man["runtime_parameters"]["a_kappa"] == cfg.lateral.a_kappa
    for f in man["files"]:
        assert (d / f).is_file()
    assert f'"{config_hash(cfg)}"' in (d / "wheelslip_ctrl.h").read_text()


def test_generation_is_deterministic_and_follows_the_configuration(cfg, tmp_path):
    a = generate(cfg, tmp_path / "a")
    b = generate(cfg, tmp_path / "b")
    for f in ("wheelslip_ctrl.c", "wheelslip_ctrl.h", "main.c", "Makefile", "manifest.json"):
        assert (a / f).read_bytes() == (b / f).read_bytes()
    cfg2 = update_config(cfg, {"mpc": {"N": 300}, "esc": {"frequency": 2.0}})
    c = generate(cfg2, tmp_path / "c")
    ca = parse_constants((a / "wheelslip_ctrl.c").read_text())
    cc = parse_constants((c / "wheelslip_ctrl.c").read_text())
    p2 = compile_params(cfg2, "mpc-esc")
    assert cc["WSC_MPC_K3"] == p2.mpc.k3 != ca["WSC_MPC_K3"]
    assert cc["WSC_ESC_B0"] == p2.esc.b0 != ca["WSC_ESC_B0"]
    assert json.loads((c / "manifest.json").read_text())["config_hash"] == config_hash(cfg2)


def test_layout_covers_the_python_state_and_signals():
    """A new slot in the Python controller state or in Measurement must reach the C structs."""
    c_state = {f.name for f in STATE_FIELDS}
    st = StackState()
    py_state = {"vx", "kappa_est", "kappa_ref"}
    blocks = [f.name for f in dataclasses.fields(st)
              if dataclasses.is_dataclass(getattr(st, f.name))]
    assert {"sup", "mpc", "pid", "esc", "smc", "stab", "speed", "plaus"} <= set(blocks)
    for block in blocks:
        py_state |= {f"{block}_{s}" for s in type(getattr(st, block)).__slots__}
    # the setters' copies of parameters (C only: torque derating, on/off, gains); the ESC switch,
    # the sample counters and the SMC ramp memory are in the Python state (esc_on, sup_n_active,
    # smc_rho0, smc_n)
    assert SETTER_FIELDS == {"a_kappa", "a_0", "kappa_min", "kappa_max", "torque_min",
                             "torque_max", "enabled", "gain_set"}
    assert {"esc_on", "sup_n_active", "smc_rho0", "smc_n"} <= py_state
    assert c_state == py_state | SETTER_FIELDS
    check_state_layout(target_for(compile_params(controller_config(), "mpc-esc"), {}))
    meas = {f.name for f in dataclasses.fields(Measurement)} - {"t"}
    assert {f.name for f in INPUT_FIELDS} == meas
    assert {"motor_torque", "active", "kappa_ref"} <= {f.name for f in OUTPUT_FIELDS}


@pytest.mark.parametrize("name", TARGETS)
def test_c_sources_respect_the_embedded_rules(cfg, tmp_path, name):
    """No heap, no recursion, no mutable file-scope variables, fixed-size arrays only."""
    d = generate(cfg, tmp_path, controller=name)
    src = (d / "wheelslip_ctrl.c").read_text() + (d / "wheelslip_ctrl.h").read_text()
    code = re.sub(r"/\*.*?\*/", "", src, flags=re.S)
    code = re.sub(r"#ifdef __cplusplus\n.*?#endif\n", "", code, flags=re.S)
    for word in ("malloc", "calloc", "realloc", "free(", "alloca", "printf", "[]"):
        assert word not in code
    # file-scope declarations: only functions, typedefs and preprocessor lines
    depth = 0
    for line in code.splitlines():
        immutable = line.startswith("static const ") and line.endswith("= {")  # gain tables
        if depth == 0 and line.strip() and not line.startswith(("#", "typedef", "}", "{", " ")):
            assert "(" in line or immutable, f"file-scope variable? {line!r}"
        depth += line.count("{") - line.count("}")
    # no function calls itself
    bodies = re.findall(r"^(?:static )?\w[\w ]*?\*?(\w+)\(([^)]*)\)\n\{(.*?)^\}", code, re.M | re.S)
    assert len(bodies) >= 10
    for fname, _, body in bodies:
        assert not re.search(rf"\b{fname}\(", body), f"{fname} is recursive"


def test_c_literal_is_exact():
    for v in (0.1, -400.0, 1e-300, 2.0 / 3.0, 6.283185307179586, -0.0):
        text = c_real(v)
        num = re.search(r"WS_C\(([^)]*)\)", text).group(1)
        assert float(num) * (-1.0 if text.startswith("(-") else 1.0) == v
    assert c_real(-2.5) == "(-WS_C(2.5))"


def test_errors(cfg, tmp_path):
    with pytest.raises(CodegenError, match="controller: expected one of"):
        generate(cfg, tmp_path, controller="none")
    with pytest.raises(CodegenError, match="config: expected a ControllerConfig, got dict"):
        generate({}, tmp_path)
    bad = update_config(cfg, {"esc": {"activation_delay": float("inf")}})
    with pytest.raises(CodegenError, match="esc.activation_delay: expected a finite delay"):
        generate(bad, tmp_path)
    bad = update_config(cfg, {"esc": {"ay_threshold": float("inf")}})
    with pytest.raises(CodegenError, match=r"WSC_ESC_AY \(ESC off above.*expected a finite value"):
        generate(bad, tmp_path)
    (tmp_path / "file").write_text("")
    with pytest.raises(CodegenError, match="cannot create the directory"):
        generate(cfg, tmp_path / "file" / "sub")
    with pytest.raises(CodegenError, match="expected a finite value"):
        c_real(float("nan"))


def test_a_state_field_missing_from_the_c_layout_is_refused(monkeypatch):
    import importlib

    gen = importlib.import_module("wheelslip.codegen.generate")
    monkeypatch.setattr(gen, "STATE_FIELDS", gen.STATE_FIELDS[:-1])
    with pytest.raises(CodegenError, match=r"C state layout: .*kappa_ref"):
        check_state_layout(target_for(compile_params(controller_config(), "mpc-esc"), {}))


@pytest.mark.parametrize("name", TARGETS)
def test_reset_is_generated_from_the_state_defaults(cfg, tmp_path, name):
    """The C reset sets every Python state field to its reset value: the estimates from the
    parameters, the rest from the dataclass defaults; the ESC switch only at init."""
    src = (generate(cfg, tmp_path, controller=name) / "wheelslip_ctrl.c").read_text()
    reset = src[src.index("void wheelslip_ctrl_reset("):src.index("void wheelslip_ctrl_init(")]
    init = src[src.index("void wheelslip_ctrl_init("):src.index("void wheelslip_ctrl_step(")]
    assert "s->esc_kappa_hat = WSC_ESC_KAPPA_INIT;" in reset
    assert "s->smc_kappa_hat = WSC_SMC_KAPPA_INIT;" in reset
    assert "s->stab_scale = WS_C(1.0);" in reset and "s->mpc_z[j] = WS_C(0.0);" in reset
    assert "esc_on" not in reset and "s->esc_on = 1;" in init
    for f in STATE_FIELDS:
        if f.name not in SETTER_FIELDS | {"esc_on"}:
            assert f"s->{f.name}" in reset, f.name
