"""The plant's RK4 (vehicle/integrate.py): the first stage's reuse of the previous period's output
evaluation changes no number, and a run compiles only the tire version it uses."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from wheelslip.bench import mf61_bench_tire
from wheelslip.vehicle import integrate as IN
from wheelslip.vehicle import layout as LY
from wheelslip.vehicle.dynamics import tire_rows

#: a road whose friction steps in time (the time enters the right-hand side) and in distance
ROAD = {"mu": 0.9, "mu_right": 0.7, "time_steps": [(0.35, 0.5, 0.6), (0.62, 1.0, 0.8)],
        "time_ramp": 0.04, "distance_steps": [(9.0, 0.6, 0.9)], "distance_ramp": 1.5}


def inputs(k: int) -> np.ndarray:
    """Torque, brake pedal and steering of period ``k``: every input changes, some hold."""
    torque = 600.0 * np.sin(0.05 * k) if k % 40 < 30 else 0.0
    brake = 0.4 if 90 <= k < 110 else 0.0
    steer = 0.03 * np.sin(0.02 * k) if k >= 60 else 0.0  # held at 0, then moving
    return np.array([torque, brake, steer])


def run(plant, n: int, fresh: bool) -> np.ndarray:
    """Outputs after each of ``n`` periods; ``fresh``: a new scratch every period (no reuse)."""
    x = plant.state.copy()
    dbuf = plant.delay_buf.copy()
    dpos = plant.delay_pos.copy()
    out = np.zeros(LY.NOUT)
    p4 = tire_rows(plant.par)
    work = IN.new_work()
    uu = np.empty(LY.NU)
    rows = []
    for k in range(n):
        if fresh:
            work = IN.new_work()
        bad = IN.integrate_with(x, k * plant.ts, inputs(k), plant.par, dbuf, dpos, plant.n_sub,
                                plant.dt, out, p4, work, uu)
        assert bad == -1
        rows.append(np.concatenate([x, out]))
    return np.array(rows)


@pytest.mark.parametrize("version", ["mf52", "mf61"])
@pytest.mark.parametrize("road", [ROAD, {"mu": 1.0}], ids=["time-steps", "uniform"])
def test_reusing_the_output_evaluation_changes_no_number(car, make_plant, version, road):
    if version == "mf61":
        from wheelslip.vehicle.plant import Plant

        plant = Plant(car, mf61_bench_tire(), road)
    else:
        plant = make_plant(road)
    plant.reset(vx0=8.0, seed=0)
    a = run(plant, 160, fresh=False)
    b = run(plant, 160, fresh=True)
    np.testing.assert_array_equal(a, b)
    if road is ROAD:  # its friction did change under the car, in time and in distance
        assert np.ptp(a[:, LY.NX + LY.O_MU]) > 0.1


def test_a_changed_state_is_not_mistaken_for_the_last_one(make_plant):
    plant = make_plant()
    plant.reset(vx0=10.0, seed=0)
    out, uu, p4 = np.zeros(LY.NOUT), np.empty(LY.NU), tire_rows(plant.par)
    u = np.array([300.0, 0.0, 0.0])

    def step(x, t, work, ring):
        return IN.integrate_with(x, t, u, plant.par, ring[0], ring[1], plant.n_sub, plant.dt,
                                 out, p4, work, uu)

    x, work = plant.state.copy(), IN.new_work()
    ring = (plant.delay_buf.copy(), plant.delay_pos.copy())
    step(x, 0.0, work, ring)
    x[LY.X_VX] += 1.0  # e.g. a user's edit of plant.state between steps
    y, ring_y = x.copy(), (ring[0].copy(), ring[1].copy())
    step(x, plant.ts, work, ring)  # the last output evaluation is at another state
    step(y, plant.ts, IN.new_work(), ring_y)
    np.testing.assert_array_equal(x, y)


def test_a_run_compiles_one_tire_version(tmp_path):
    code = (
        "from wheelslip.sim.runner import simulate\n"
        "from wheelslip.sim import compiled\n"
        "from wheelslip.vehicle import integrate as IN\n"
        "simulate('launch', controller='none', duration=0.05, loop='compiled')\n"
        "print(len(IN._INTEGRATORS[0].signatures), len(IN._INTEGRATORS[1].signatures),"
        " len(compiled._LOOPS[0].signatures), len(compiled._LOOPS[1].signatures))\n"
    )
    env = {**os.environ, "WHEELSLIP_AOT": "0"}  # numba's compilation, not the extension's
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                       env=env)
    assert r.stdout.split() == ["1", "0", "1", "0"]  # MF 5.2 only, cached or compiled
