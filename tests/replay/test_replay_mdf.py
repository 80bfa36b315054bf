"""Replay of MDF4 logs (asammdf): the same channels as simulate's result.csv, written as MDF4,
reproduce the command exactly; a channel with its own, slower time base is held."""

from __future__ import annotations

import numpy as np

from wheelslip.replay import ECU_INPUTS, replay
from wheelslip.replay.logs import write_mdf
from wheelslip.setup.config import load_config

from .conftest import SCENARIO


def test_mdf4_replay_reproduces_the_command_exactly(sim_run, tmp_path):
    res, _ = sim_run
    chans = {c: res[c] for c in (*ECU_INPUTS, "motor_torque_cmd")}
    log = write_mdf(res.t, chans, tmp_path / "run.mf4")
    rep = replay(log, "mpc-esc", load_config(), scenario=SCENARIO)
    np.testing.assert_array_equal(rep.columns["t"], res.t)
    assert np.max(np.abs(rep.columns["motor_torque_cmd"] - res["motor_torque_cmd"])) <= 1e-9
    assert rep.columns["ctrl_active"].max() == 1.0
    np.testing.assert_array_equal(rep.logged["motor_torque_cmd"], res["motor_torque_cmd"])


def test_mdf4_channels_on_their_own_time_bases_are_held(sim_run, tmp_path):
    res, _ = sim_run
    log = tmp_path / "mixed.mf4"
    from asammdf import MDF, Signal

    mdf = MDF(version="4.10")
    fast = [c for c in ECU_INPUTS if c != "steering"]
    mdf.append([Signal(res[c], res.t, name=c) for c in fast])
    mdf.append([Signal(res["steering"][::4], res.t[::4], name="steering")])  # 20 ms
    mdf.save(str(log), overwrite=True)
    mdf.close()
    rep = replay(log, "mpc-esc", load_config(), scenario=SCENARIO)
    held = rep.logged["steering"]
    np.testing.assert_array_equal(held[: 4 * (held.size // 4)].reshape(-1, 4)[:, 3],
                                  res["steering"][: 4 * (held.size // 4) : 4])
