"""``wheelslip export-c``, the delay count, and the c_step_ns figure."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.codegen import c_step_ns
from wheelslip.codegen.generate import c_samples_until
from wheelslip.config import config_hash
from wheelslip.errors import CodegenError
from wheelslip.setup import controller_config_for
from wheelslip.setup.config import load_config

runner = CliRunner()


def test_export_c_from_a_toml_file(compiler, tmp_path):
    toml = tmp_path / "car.toml"
    toml.write_text("[controller.mpc]\nN = 400\n[controller.lateral]\na_kappa = 1.5\na_0 = 6.0\n")
    out = tmp_path / "c"
    res = runner.invoke(app, ["export-c", "--config", str(toml), "--out", str(out), "--check"])
    assert res.exit_code == 0, res.output
    assert res.output.strip() == f"wrote mpc-esc C library to {out}/ (smoke tests passed)"
    man = json.loads((out / "manifest.json").read_text())
    cfg = load_config(toml)
    ccfg = controller_config_for(cfg)
    assert man["config_hash"] == config_hash(ccfg)
    assert man["source"] == {
        "config_file": str(toml.resolve()), "full_config_hash": config_hash(cfg)
    }
    assert man["config"]["mpc"]["N"] == 400
    assert man["runtime_parameters"]["a_kappa"] == 1.5
    # the car sets the model and limits (not the ControllerConfig defaults)
    assert man["parameters"]["WSC_TORQUE_MAX"] == cfg.vehicle.motor.torque_max
    assert (out / "smoke").is_file() and (out / "smoke_float").is_file()


def test_export_c_pid_smc_without_check(tmp_path):
    res = runner.invoke(app, ["export-c", "--out", str(tmp_path), "--controller", "pid-smc"])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "manifest.json").read_text())["controller"] == "pid-smc"
    assert "WSC_SMC_U0" in (tmp_path / "wheelslip_ctrl.c").read_text()


@pytest.mark.parametrize("args,msg", [
    (["--controller", "none"], "error: --controller: expected one of mpc-esc, mpc, pid-smc, pid"),
    (["--config", "missing.toml"],
     "error: --config: expected a TOML configuration file, but missing.toml does not exist"),
])
def test_export_c_errors_are_one_line(tmp_path, args, msg):
    res = runner.invoke(app, ["export-c", "--out", str(tmp_path / "x"), *args])
    assert res.exit_code == 2
    assert res.output.strip() == msg or res.output.strip().startswith(msg)
    assert res.output.count("\n") == 1


def test_the_c_sample_count_reproduces_the_python_sum():
    """The count at which Python's running sum of Ts first reaches the delay."""
    assert c_samples_until(0.0, 0.005) == 0
    assert c_samples_until(1.0, 0.005) == 200  # 200 * 0.005 sums to 1.0000000000000007 >= 1
    assert c_samples_until(0.3, 0.1) == 3  # 0.1 + 0.1 + 0.1 = 0.30000000000000004
    assert c_samples_until(1.0, 0.1) == 11  # ten times 0.1 sums to 0.9999999999999999 < 1
    for delay, ts in [(1.0, 0.005), (0.37, 0.005), (2.0, 0.001), (0.6, 0.2)]:
        n = c_samples_until(delay, ts)
        t = 0.0
        for _ in range(n - 1):
            t += ts
        assert t < delay <= t + ts
    # in float32 the same sum is 0.99999923 after 200 samples: a float t_active would be late
    assert np.float32(np.cumsum(np.full(200, 0.005, dtype=np.float32))[-1]) < 1.0
    with pytest.raises(CodegenError, match="esc.activation_delay: expected a finite delay"):
        c_samples_until(math.inf, 0.005)


def test_c_step_ns_is_a_positive_figure(compiler):
    ns = c_step_ns(n=20_000)
    assert math.isfinite(ns) and ns > 0.0
