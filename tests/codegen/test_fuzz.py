"""The exported C under hostile input: bursts of NaN, +-Inf, +-1e30, 1e-30 and random +-1e4 on
random inputs and random setter calls (``fuzz.c``, built with AddressSanitizer and UBSan): the
torque stays finite and within its limits, every state field finite, the estimate in range."""

from __future__ import annotations

import subprocess

import pytest

from wheelslip.codegen import generate
from wheelslip.codegen.builder import build_fuzz
from wheelslip.codegen.generate import SANITIZE_FLAGS
from wheelslip.setup import controller_config_for
from wheelslip.setup.config import load_config

SAMPLES = 200_000


@pytest.fixture(scope="module")
def sanitizers(compiler, tmp_path_factory):
    """Skip where the compiler cannot build with the sanitizers (no libasan/libubsan)."""
    d = tmp_path_factory.mktemp("probe")
    (d / "probe.c").write_text("int main(void) { return 0; }\n")
    run = subprocess.run([compiler, *SANITIZE_FLAGS, "-o", "probe", "probe.c"], cwd=d,
                         capture_output=True, text=True)
    if run.returncode != 0 or subprocess.run([str(d / "probe")]).returncode != 0:
        pytest.skip(f"{compiler} cannot build with {' '.join(SANITIZE_FLAGS)} here")
    return compiler


def _fuzz(tmp_path, compiler, controller, real, overrides=None, seed=1):
    d = generate(controller_config_for(load_config(overrides=overrides)), tmp_path,
                 controller=controller)
    exe = build_fuzz(d, real=real, cc=compiler)
    return subprocess.run([str(exe), str(SAMPLES), str(seed)], capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize(("controller", "real"), [("mpc-esc", "double"), ("mpc-esc", "float"),
                                                  ("pid-smc", "float"), ("pid", "double")])
def test_hostile_input_never_reaches_the_torque_or_the_state(tmp_path, sanitizers, controller,
                                                             real):
    run = _fuzz(tmp_path, sanitizers, controller, real)
    assert run.returncode == 0 and run.stdout.startswith("ok:"), run.stdout + run.stderr


def test_without_the_plausibility_checks_the_float_build_breaks(tmp_path, sanitizers):
    """The same fuzz with [controller.plausibility] off: finite garbage (1e30) overflows the
    float build's filters, the state goes non-finite and the torque with it."""
    run = _fuzz(tmp_path, sanitizers, "mpc-esc", "float",
                {"controller": {"plausibility": {"enabled": False}}})
    assert run.returncode == 1 and "state fields not finite" in run.stdout
