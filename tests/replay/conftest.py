"""A short closed-loop run of the default car with MPC + ESC, shared by the replay tests."""

from __future__ import annotations

import pytest

from wheelslip.sim.runner import simulate

#: Braking from 50 m/s: the controller takes over within the first second.
SCENARIO = "paper-braking-mu-drop"


@pytest.fixture(scope="session")
def sim_run(tmp_path_factory):
    """(SimResult, path of its result.csv) of 1.5 s of ``SCENARIO`` with mpc-esc."""
    res = simulate(SCENARIO, controller="mpc-esc", duration=1.5)
    path = tmp_path_factory.mktemp("sim") / "result.csv"
    res.to_csv(path)
    return res, path
