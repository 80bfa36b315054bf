"""Runner and configuration: determinism, provenance, controller model taken from the car."""

import numpy as np
import pytest

from wheelslip.errors import ConfigError
from wheelslip.scenarios import get_scenario
from wheelslip.setup import controller_config_for
from wheelslip.setup.config import load_config, scenario_config
from wheelslip.setup.derive import effective_wheel_inertia
from wheelslip.sim.runner import simulate


def test_same_seed_same_numbers_other_seed_other_noise():
    a = simulate("paper-braking-mu-drop", controller="mpc-esc", duration=1.5, seed=3)
    b = simulate("paper-braking-mu-drop", controller="mpc-esc", duration=1.5, seed=3)
    c = simulate("paper-braking-mu-drop", controller="mpc-esc", duration=1.5, seed=4)
    for name in a.channels:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert not np.array_equal(a["meas_omega_RL"], c["meas_omega_RL"])
    assert a.meta["config_hash"] == b.meta["config_hash"] and a.meta["seed"] == 3


def test_result_table_and_sampling():
    res = simulate("coast-down", duration=0.5)
    df = res.to_pandas()
    assert df.shape[0] == 101 and df["t"].iloc[-1] == pytest.approx(0.5)
    assert res.dt == pytest.approx(0.005)
    assert res.wheels("fz").shape == (101, 4)


def test_controller_model_comes_from_the_car_unless_the_user_sets_it():
    cfg = load_config(overrides={"vehicle": {"driveline": {"gear_ratio": 8.0}}})
    cc = controller_config_for(cfg)
    assert cc.model.gear_ratio == 8.0
    assert cc.model.wheel_inertia == pytest.approx(effective_wheel_inertia(cfg.vehicle))
    assert cc.limits.torque_max == cfg.vehicle.motor.torque_max
    user = load_config(overrides={"controller": {"model": {"gear_ratio": 7.0}}})
    assert controller_config_for(user).model.gear_ratio == 7.0


def test_scenario_settings_apply_unless_the_user_sets_them():
    sc = get_scenario("paper-esc-cycles")
    assert scenario_config(load_config(), sc).controller.esc.kappa_init == 0.03
    user = load_config(overrides={"controller": {"esc": {"kappa_init": 0.05}}})
    assert scenario_config(user, sc).controller.esc.kappa_init == 0.05


def test_tire_scaling_from_config_reaches_the_tire():
    cfg = load_config(overrides={"tire": {"LMUX": 0.5}})
    assert cfg.make_tire()["LMUX"] == 0.5
    with pytest.raises(ConfigError, match="LFOO"):
        load_config(overrides={"tire": {"LFOO": 1.0}})


def test_road_section_replaces_the_scenarios_road():
    cfg = load_config(overrides={"road": {"mu": 0.3}})
    res = simulate("launch", config=cfg, duration=0.2)
    assert np.all(res["mu_RL"] == pytest.approx(0.3))


_EDGE_FLOATS = [0.0, -0.0, np.nan, np.inf, -np.inf, 1e-5, 1.5e-4, 1e16, 9999999999999998.0,
                1.0000000000000002, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
                0.1 + 0.2, -123456789012345680.0, 1 / 3]


def test_csv_is_the_bytes_pandas_writes(tmp_path):
    from wheelslip.sim.result import SimResult

    rng = np.random.default_rng(5)
    n = len(_EDGE_FLOATS)
    ch = {"edge": np.array(_EDGE_FLOATS), "rand": rng.standard_normal(n) * 10.0 ** rng.integers(
        -12, 12, n), "mu_RL": np.full(n, np.nan)}
    for res in (SimResult(t=np.arange(n) * 0.005, channels=ch),
                SimResult(t=np.zeros(0), channels={"a": np.zeros(0)}),
                SimResult(t=np.arange(3.0), channels={"flag": np.array([True, False, True]),
                                                      "odd, name": np.ones(3)})):
        res.to_csv(tmp_path / "a.csv")
        res.to_pandas().to_csv(tmp_path / "b.csv", index=False)
        assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
