"""The numba right-hand side equals the independent numpy reference; slip helper equals slip.py."""

from __future__ import annotations

import numpy as np
import pytest

from wheelslip import slip
from wheelslip.vehicle import driveline as DL
from wheelslip.vehicle import dynamics as D
from wheelslip.vehicle import layout as LY
from wheelslip.vehicle.reference import rhs_reference
from wheelslip.vehicle.road import RoadConfig


def _random_state(rng, plant, vx):
    x = plant.initial_state(vx)
    x[LY.X_VY] = rng.normal(0, 0.5)
    x[LY.X_R] = rng.normal(0, 0.2)
    x[LY.X_PSI] = rng.uniform(-3, 3)
    x[LY.X_S] = rng.uniform(0, 200)
    x[LY.X_OM : LY.X_OM + 4] *= 1 + rng.normal(0, 0.05, 4)
    x[LY.X_KT : LY.X_KT + 4] = rng.normal(0, 0.08, 4)
    x[LY.X_AT : LY.X_AT + 4] = rng.normal(0, 0.05, 4)
    x[LY.X_WM] *= 1 + rng.normal(0, 0.03)
    x[[LY.X_THL, LY.X_THR]] = rng.normal(0, 0.03, 2)
    x[LY.X_TM] = rng.uniform(-400, 400)
    x[LY.X_BR] = rng.uniform(0, 0.5)
    x[[LY.X_AXF, LY.X_AYF]] = rng.normal(0, 4, 2)
    return x


@pytest.mark.parametrize("vx", [0.0, 0.3, 3.0, 25.0, 60.0])
def test_numba_rhs_equals_numpy_reference(make_plant, car, tire, vx):
    road = RoadConfig(
        mu=0.8, mu_right=0.6, time_steps=[(1.0, 0.5, 0.7)], time_ramp=2.0,
        distance_steps=[(100.0, 0.9, 0.4)], distance_ramp=30.0, grade=0.03,
    )
    plant = make_plant(road)
    rng = np.random.default_rng(int(vx * 10))
    for _ in range(6):
        x = _random_state(rng, plant, vx)
        u = np.array([rng.uniform(-500, 500), rng.uniform(0, 1), rng.normal(0, 0.05)])
        t = rng.uniform(0, 4)
        dx = D.rhs(t, x, u, plant.par)
        out = D.outputs(t, x, u, plant.par)
        dx_ref, ref = rhs_reference(t, x, u, car, tire.packed, road)
        scale = np.maximum(np.abs(dx_ref), 1e-6 * np.max(np.abs(dx_ref)))
        np.testing.assert_allclose(dx, dx_ref, rtol=1e-9, atol=0, err_msg=str(scale))
        for q in ("fx", "fy", "fz", "mu", "re", "brake_torque", "kappa"):
            got = out[[plant.channels.index(f"{q}_{w}") for w in LY.WHEELS]]
            np.testing.assert_allclose(got, ref[q], rtol=1e-9, atol=1e-9, err_msg=q)
        np.testing.assert_allclose(out[LY.O_TSHL : LY.O_TSHR + 1], ref["shaft_torque"], rtol=1e-9)
        assert out[LY.O_TC] == pytest.approx(ref["lsd_torque"], rel=1e-9, abs=1e-9)


def test_iso_slip_scalar_matches_slip_module():
    rng = np.random.default_rng(1)
    for _ in range(200):
        om, vx, r = rng.uniform(-5, 100), rng.uniform(-2, 40), rng.uniform(0.2, 0.4)
        assert D.iso_slip_scalar(om, vx, r) == pytest.approx(float(slip.iso_slip(om, vx, r)))


def test_lsd_solver_solves_its_equation():
    rng = np.random.default_rng(2)
    for _ in range(300):
        b, c = rng.normal(0, 500), rng.uniform(1, 50)
        t_lock, w0 = rng.uniform(0, 3000), rng.uniform(0.05, 5)
        z = DL.lsd_speed_difference(b, c, t_lock, w0)
        assert c * z + t_lock * np.tanh(z / w0) == pytest.approx(b, rel=1e-10, abs=1e-8)
