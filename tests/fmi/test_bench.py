"""The ``fmu_step_ns`` figure: one FMU communication step costs at most twice the C library's
step, measured here side by side (best of several short loops each, on a shared machine)."""

from __future__ import annotations

from wheelslip.codegen import c_step_ns
from wheelslip.fmi.timing import fmu_step_ns


def test_an_fmu_step_costs_at_most_twice_the_c_step(fmu):
    path = fmu("mpc-esc")
    c = min(c_step_ns(n=200_000) for _ in range(2))
    f = min(fmu_step_ns(path, n=200_000, repeats=5) for _ in range(2))
    assert 0 < f <= 2.0 * c, (f, c)
