"""The exported C for a real ECU: torque-limit setters (derating), a master on/off switch,
run-time selectable MPC gain sets and fixed-width integers in the API, documented in the header."""

from __future__ import annotations

import re

import numpy as np
import pytest

from wheelslip.codegen import build, generate, load
from wheelslip.errors import CodegenError, ControllerError
from wheelslip.setup import controller_config_for
from wheelslip.setup.config import load_config
from wheelslip.signals import Measurement


def _cfg(**mpc):
    over = {"controller": {"mpc": mpc}} if mpc else None
    return controller_config_for(load_config(overrides=over))


def _launch(n: int = 300):
    """Measurements of a full-torque launch whose rear wheels spin up (the controller acts)."""
    r = 0.325
    for k in range(n):
        vx = 5.0 + 0.02 * k
        slip = min(0.25, 0.002 * k)
        yield Measurement(wheel_speed=np.array([vx / r, vx / r, vx * (1 + slip) / r,
                                                vx * (1 + slip) / r]), vx_est=vx, ax=3.0,
                          torque_request=500.0)


@pytest.fixture(scope="module")
def two_sets(tmp_path_factory, compiler):
    """mpc-esc with gain sets (paper, P=800 Q=100 N=200), and the second alone as set 0."""
    other = _cfg(P=800.0, Q=100.0, N=200)
    d = generate(_cfg(), tmp_path_factory.mktemp("sets"), controller="mpc-esc",
                 gain_sets=[(other, "other.toml")])
    d1 = generate(other, tmp_path_factory.mktemp("one"), controller="mpc-esc")
    return d, build(d, cc=compiler), build(d1, cc=compiler)


def test_the_header_documents_the_api_with_fixed_width_integers(two_sets):
    h = (two_sets[0] / "wheelslip_ctrl.h").read_text()
    assert "#include <stdint.h>" in h and "#define WHEELSLIP_CTRL_GAIN_SETS 2" in h
    for fn in ("set_torque_limits", "set_enabled", "select_gain_set", "set_lateral_map",
               "set_esc_enabled", "set_slip_limits"):
        m = re.search(rf"\*/\s*int32_t wheelslip_ctrl_{fn}\(", h)
        assert m, f"{fn}: not declared with int32_t after its comment"
    api = h[h.index("typedef struct"):]
    assert not re.search(r"(?<![\w])int (?!32)", api), "a plain int left in the API"
    assert "derating" in h and "Master switch" in h


def test_derated_torque_limits_hold_in_every_mode(two_sets):
    c = load(two_sets[1])
    c.set_torque_limits(-100.0, 120.0)
    us = [c.step(m).motor_torque for m in _launch()]
    assert max(us) <= 120.0 and min(us) >= -100.0 and max(us) == pytest.approx(120.0)
    for bad in ((-600.0, 100.0), (10.0, 100.0), (-100.0, 600.0), (-10.0, -5.0), (np.nan, 1.0)):
        with pytest.raises(ControllerError, match="torque limits"):
            c.set_torque_limits(*bad)
    c.init()  # back to the configured limits
    assert max(c.step(m).motor_torque for m in _launch()) > 120.0


def test_the_master_switch_passes_the_driver_through_and_restarts_clean(two_sets):
    c, ref = load(two_sets[1]), load(two_sets[1])
    c.set_enabled(False)
    for m in _launch(100):
        cmd = c.step(m)
        assert cmd.motor_torque == 500.0 and not cmd.active
        assert c.diagnostics["mode"] == "driver"
    c.set_enabled(True)  # from a reset: the same as a controller that never ran
    for m in list(_launch())[100:200]:
        assert c.step(m).motor_torque == ref.step(m).motor_torque


def test_a_selected_gain_set_is_bit_for_bit_that_configuration(two_sets):
    both, alone = load(two_sets[1]), load(two_sets[2])
    assert [g["N"] for g in both.manifest["gain_sets"]] == [1450, 200]
    both.select_gain_set(1)
    ua = [both.step(m).motor_torque for m in _launch()]
    ub = [alone.step(m).motor_torque for m in _launch()]
    assert ua == ub and len(set(ua)) > 10
    both.init()
    assert [both.step(m).motor_torque for m in _launch()] != ub  # set 0 is another controller
    with pytest.raises(ControllerError, match="gain set"):
        both.select_gain_set(2)


def test_a_gain_set_with_another_model_or_for_a_pid_is_refused(tmp_path):
    car = controller_config_for(load_config(overrides={"vehicle": {"motor": {"delay": 0.01}}}))
    with pytest.raises(CodegenError, match="same prediction model"):
        generate(_cfg(), tmp_path / "a", controller="mpc-esc", gain_sets=[(car, "slow.toml")])
    with pytest.raises(CodegenError, match="no MPC gains"):
        generate(_cfg(), tmp_path / "b", controller="pid-smc", gain_sets=[(_cfg(), "x.toml")])


def test_export_c_gain_set_option(tmp_path, compiler):
    from typer.testing import CliRunner

    from wheelslip.cli import app

    wet = tmp_path / "wet.toml"
    wet.write_text("[controller.mpc]\nP = 800.0\nQ = 100.0\nN = 200\n")
    res = CliRunner().invoke(app, ["export-c", "--out", str(tmp_path / "e"), "--gain-set",
                                   str(wet), "--check"])
    assert res.exit_code == 0, res.output
    c = load(build(tmp_path / "e", cc=compiler))
    assert c.manifest["gain_sets"][1]["source"] == str(wet)
    c.select_gain_set(1)
