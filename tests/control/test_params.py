"""Each run-time parameter field is declared once (:mod:`wheelslip.control.params`): its doc, its C
constant and the configuration field it copies; the compile functions copy those fields, and the
exported C names every declared constant."""

from __future__ import annotations

import re
from dataclasses import fields, is_dataclass

import pytest

from wheelslip.codegen import TARGETS, generate
from wheelslip.control.config import ControllerConfig, controller_config
from wheelslip.control.diagnosis import DiagnosisParams
from wheelslip.control.esc import ESCParams
from wheelslip.control.mpc import MPCParams
from wheelslip.control.params import c_constants, doc, from_config, is_param, param, source
from wheelslip.control.pid import PIDParams
from wheelslip.control.plausible import PlausibilityParams
from wheelslip.control.sliding_mode import SMCParams
from wheelslip.control.speed import SpeedParams
from wheelslip.control.stability import StabilityParams
from wheelslip.control.stack import StackParams, compile_params
from wheelslip.control.supervisor import SupervisorParams

BLOCKS = {"sup": SupervisorParams, "mpc": MPCParams, "pid": PIDParams, "esc": ESCParams,
          "smc": SMCParams, "stab": StabilityParams, "speed": SpeedParams,
          "plaus": PlausibilityParams, "diag": DiagnosisParams}
CLASSES = [StackParams, *BLOCKS.values()]


def _config_field(path: str):
    section, name = path.split(".")
    return ControllerConfig.model_fields[section].annotation.model_fields[name]


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_every_parameter_field_is_declared_with_a_doc(cls):
    for f in fields(cls):
        sub = f.type if isinstance(f.type, type) else None
        if cls is StackParams and f.name in BLOCKS:
            assert not is_param(f) and (sub is None or is_dataclass(sub))
            continue
        assert is_param(f), f"{cls.__name__}.{f.name}: declare it with param()"
        assert doc(f).strip(), f"{cls.__name__}.{f.name}: no doc"
        if source(f):
            _config_field(source(f))  # the configuration field exists


def test_the_c_constants_are_unique_and_every_one_is_exported(tmp_path):
    declared = [c for cls in CLASSES for c, _ in c_constants(cls)]
    assert len(declared) == len(set(declared))
    exported = set()
    for name in TARGETS:
        src = (generate(controller_config(), tmp_path / name, controller=name)
               / "wheelslip_ctrl.c").read_text()
        exported |= set(re.findall(r"^#define WSC_(\w+) ", src, re.M))
    assert set(declared) <= exported, sorted(set(declared) - exported)


def test_a_plain_copy_is_the_configuration_value():
    cfg = controller_config({"esc": {"gate_slip": 3.25, "kappa_init": 0.041},
                             "supervisor": {"launch_slip_max": 0.25},
                             "estimator": {"free_torque": 33.0}, "lateral": {"a_0": 7.5}})
    p = compile_params(cfg, "mpc-esc")
    for block, cls in [("", StackParams), *BLOCKS.items()]:
        obj = getattr(p, block) if block else p
        for f in fields(cls):
            if is_param(f) and source(f):
                section, name = source(f).split(".")
                assert getattr(obj, f.name) == getattr(getattr(cfg, section), name), f.name
    assert (p.esc.gate_slip, p.esc.prior, p.sup.launch_kappa_max) == (3.25, 0.041, 0.25)
    assert (p.speed.free_torque, p.a_0) == (33.0, 7.5)


def test_the_doc_of_a_copy_is_the_configuration_description():
    f = next(f for f in fields(ESCParams) if f.name == "ay")
    assert doc(f) == _config_field("esc.ay_threshold").description


def test_declarations_refuse_what_they_cannot_use():
    with pytest.raises(TypeError, match="doc or the configuration field"):
        param()
    with pytest.raises(TypeError):  # a field not filled from the configuration nor given
        from_config(PIDParams, {"pid": ControllerConfig().pid})
