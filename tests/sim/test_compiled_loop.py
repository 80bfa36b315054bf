"""The compiled closed loop (driver, exported C controller, plant, sensors, recorder in numba)
gives the Python reference loop's numbers bit for bit: every recorded channel, every registered
scenario with every controller, sensor delays/noise/quantisation, the user scenarios' speed-trace
driver and another car; drivers and controllers it does not know keep the Python loop."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from wheelslip.codegen import find_compiler
from wheelslip.errors import ConfigError, SimulationDiverged
from wheelslip.scenarios import get_scenario
from wheelslip.scenarios.registry import list_scenarios
from wheelslip.setup.config import load_config
from wheelslip.sim import c_controller
from wheelslip.sim.runner import simulate
from wheelslip.sweep.faults import FaultsConfig, with_faults

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
CONTROLLERS = ("mpc-esc", "mpc", "pid-smc", "pid", "none")
needs_cc = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


@pytest.fixture(autouse=True)
def _own_cache(tmp_path_factory, monkeypatch):
    """C libraries built into a cache of this test session."""
    monkeypatch.setenv("WHEELSLIP_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))


def noisy_config():
    """The default car with sensor delays, noise and wheel-speed quantisation."""
    base = load_config()
    d = base.model_dump()
    d["vehicle"]["sensors"].update(
        wheel_speed_delay=0.01, imu_delay=0.005, wheel_speed_noise=0.05, accel_noise=0.2,
        yaw_rate_noise=0.01, wheel_speed_quantisation=0.01,
    )
    return type(base).model_validate(d)


def assert_same(a, b):
    """Same channels in the same order, every sample bit for bit (NaN where NaN)."""
    assert list(a.channels) == list(b.channels)
    for name in a.channels:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    np.testing.assert_array_equal(a.t, b.t)


def both(scenario, controller, **kw):
    py = simulate(scenario, controller=controller, backend="python", **kw)
    cl = simulate(scenario, controller=controller, backend="compiled", **kw)
    assert py.meta["loop"] == "python"
    assert cl.meta["loop"].startswith("compiled")
    return py, cl


@needs_cc
@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("scenario", [s.name for s in list_scenarios()])
def test_every_scenario_and_controller_bit_for_bit(scenario, controller):
    duration = min(get_scenario(scenario).duration, 20.0)
    py, cl = both(scenario, controller, duration=duration)
    assert_same(py, cl)
    if controller != "none":
        assert cl.meta["loop"] == "compiled, C controller"


@needs_cc
@pytest.mark.parametrize("controller", ["mpc-esc", "pid-smc"])
def test_sensor_delay_noise_and_quantisation(controller):
    py, cl = both("paper-tuning-manoeuvre", controller, config=noisy_config(), seed=5)
    assert_same(py, cl)
    assert py["ctrl_active"].mean() > 0.1  # real slip control in the comparison
    w = py["meas_omega_RL"]
    np.testing.assert_array_equal(w, np.rint(w / 0.01) * 0.01)  # quantised, in the comparison


@needs_cc
def test_the_speed_cycle_driver_stays_closed_loop():
    """paper-esc-cycles switches on the measured speed: several full cycles, same switch times."""
    py, cl = both("paper-esc-cycles", "mpc-esc", duration=40.0, seed=2)
    assert_same(py, cl)
    switches = np.count_nonzero(np.diff(np.sign(cl["torque_request"])))
    assert switches >= 3  # accelerate, brake, accelerate, brake in 40 s


@needs_cc
def test_speed_trace_driver_and_another_car():
    cfg = load_config(EXAMPLES / "fs_car.toml")
    for sc in ("speed_trace.toml", "fs_acceleration.toml"):
        for ctrl in ("none", "pid-smc"):
            py, cl = both(str(EXAMPLES / "manoeuvres" / sc), ctrl, config=cfg)
            assert_same(py, cl)


@needs_cc
@pytest.mark.parametrize("mode", ["hold", "nan"])
def test_the_sweeps_wheel_speed_dropouts_run_compiled(mode):
    """The sweep's fault wrapper: the lost samples drawn ahead from the same stream, held or NaN,
    the front axle's speed recomputed; the controller sees and the recorder shows the same."""
    for prob, samples, wheels in ((0.05, 3, ["FL", "FR", "RL", "RR"]), (0.01, 30, ["FL"]),
                                  (0.2, 1, ["RL", "FR"])):
        faults = FaultsConfig(wheel_dropout_prob=prob, wheel_dropout_samples=samples,
                              wheel_dropout_mode=mode, wheel_dropout_wheels=wheels)
        sc = with_faults(get_scenario("paper-tuning-manoeuvre"), faults, 7, 0.33)
        for ctrl in ("mpc-esc", "none"):
            py, cl = both(sc, ctrl, duration=5.0)
            assert_same(py, cl)
    if mode == "nan":
        assert np.isnan(cl["meas_omega_FR"]).any()  # dropouts in the comparison


def test_unknown_drivers_and_own_controllers_keep_the_python_loop():
    from wheelslip.scenarios import ProfileDriver

    class OwnDriver(ProfileDriver):  # a subclass may change step: not the compiled twin's
        pass

    base = get_scenario("launch")
    sc = dataclasses.replace(base, make_driver=lambda: OwnDriver(*_profile(base)))
    res = simulate(sc, controller="none", duration=0.5)
    assert res.meta["loop"] == "python"
    with pytest.raises(ConfigError, match="OwnDriver runs in Python only"):
        simulate(sc, controller="none", duration=0.5, backend="compiled")
    from wheelslip.control import make_controller

    res = simulate("launch", controller_obj=make_controller("pid"), duration=0.5)
    assert res.meta["loop"] == "python" and res.meta["controller"] == "pid"
    with pytest.raises(ConfigError, match="a controller object runs in Python"):
        simulate("launch", controller_obj=make_controller("pid"), duration=0.5,
                 backend="compiled")


def _profile(sc):
    d = sc.make_driver()
    return d.throttle, d.brake, d.steering


def test_a_failed_c_build_keeps_the_python_loop(monkeypatch):
    from wheelslip.errors import CodegenError

    def refuse(*args, **kwargs):
        raise CodegenError("build (double): cc failed: an error")

    monkeypatch.setattr(c_controller, "cached_controller", refuse)
    assert simulate("launch", controller="pid", duration=0.2).meta["loop"] == "python"
    with pytest.raises(ConfigError, match="C controller: build .double.: cc failed"):
        simulate("launch", controller="pid", duration=0.2, backend="compiled")


def test_an_unwritable_cache_keeps_the_python_loop(monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("WHEELSLIP_CACHE_DIR", str(blocker))  # a file: no directory under it
    monkeypatch.setattr(c_controller, "_loaded", {})
    res = simulate("launch", controller="pid", duration=0.2)
    assert res.meta["loop"] == "python"
    with pytest.raises(ConfigError, match="C controller cache"):
        simulate("launch", controller="pid", duration=0.2, backend="compiled")


def test_bad_backend_and_loop_names():
    with pytest.raises(ConfigError, match="loop: expected one of"):
        simulate("launch", duration=0.1, loop="fast")
    with pytest.raises(ConfigError, match="backend: expected one of"):
        simulate("launch", duration=0.1, backend="auto")
    with pytest.raises(ConfigError, match="give one of them"):
        simulate("launch", duration=0.1, backend="python", loop="compiled")


def test_loop_is_an_alias_of_backend():
    for loop, used in (("auto", "compiled"), ("compiled", "compiled"), ("python", "python")):
        assert simulate("launch", duration=0.1, loop=loop).meta["loop"] == used
    assert simulate("launch", duration=0.1, loop="python", backend="python").meta["loop"] == (
        "python")


def test_without_a_c_compiler_the_python_loop_runs(monkeypatch):
    from wheelslip.sim import backends

    monkeypatch.setattr(c_controller, "find_compiler", lambda: None)
    monkeypatch.setattr(backends, "_noted", [])
    with pytest.warns(RuntimeWarning, match="no C compiler.*Python loop"):
        res = simulate("launch", controller="pid-smc", duration=0.5)
    assert res.meta["loop"] == "python"
    with pytest.raises(ConfigError, match="no C compiler"):
        simulate("launch", controller="pid-smc", duration=0.5, backend="compiled")
    assert simulate("launch", duration=0.5).meta["loop"] == "compiled"  # none needs no C


@needs_cc
def test_a_new_configuration_runs_compiled_at_once():
    """No counting of periods: the first short run of a configuration takes the compiled loop,
    and a library on disk serves a new process (here: an emptied process cache)."""
    d = load_config().model_dump()
    d["controller"]["pid"]["kp"] = 123.456
    cfg = type(load_config()).model_validate(d)
    c_controller._loaded.clear()  # (a library loaded from another test's cache)
    assert simulate("launch", controller="pid", config=cfg, duration=0.2).meta["loop"] == (
        "compiled, C controller")
    c_controller._loaded.clear()
    built = len(c_controller.built)
    assert simulate("launch", controller="pid", config=cfg, duration=0.2).meta["loop"] == (
        "compiled, C controller")
    assert len(c_controller.built) == built  # found on disk, not rebuilt


def test_structure_key_follows_structure_and_sources_not_parameters(monkeypatch):
    from wheelslip.codegen.generate import runtime_params
    from wheelslip.control.config import controller_config
    from wheelslip.control.stack import controller_params

    def key(name, over, cc="cc"):
        cp = controller_params(name, controller_config(over))
        return c_controller.structure_key(runtime_params(cp), cc)

    assert key("pid", {}) == key("pid", {"pid": {"kp": 1.0}})  # a parameter: the same library
    assert key("mpc", {}) == key("mpc", {"mpc": {"P": 10.0, "N": 300}})
    assert key("pid", {}) != key("mpc", {}) != key("mpc-esc", {})
    assert key("mpc", {}) != key("mpc", {"model": {"actuator_delay": 0.02}})  # delay line
    assert key("mpc", {}) != key("mpc", {"mpc": {"reference_preview": False}})  # no preview
    assert key("pid", {}) != key("pid", {}, "gcc")
    before = key("pid", {})
    monkeypatch.setattr(c_controller, "sources_digest", lambda: "edited")
    assert key("pid", {}) != before


def test_divergence_is_reported_as_in_the_python_loop():
    """Half-shafts too stiff for the 2.5 ms RK4 step: the same error at the same period."""
    d = load_config().model_dump()
    d["vehicle"]["driveline"]["halfshaft_stiffness"] = 1e6
    cfg = type(load_config()).model_validate(d)
    errors = []
    for loop in ("python", "compiled"):
        with pytest.raises(SimulationDiverged) as err:
            simulate("launch", controller="none", config=cfg, duration=3.0, backend=loop)
        errors.append(str(err.value))
    assert errors[0] == errors[1] and errors[0].startswith("t = 0.030 s: state motor_speed")


def test_progress_is_reported():
    seen = []
    simulate("launch", duration=2.0, progress=seen.append, backend="compiled")
    assert len(seen) >= 50 and seen[-1] == 1.0 and seen == sorted(seen)


@needs_cc
@pytest.mark.slow
def test_the_compiled_loop_is_several_times_faster():
    """Benchmark (slow): the same 20 s run, best of 3 each, compiled vs Python loop."""
    import time

    def best(loop):
        simulate("paper-esc-cycles", controller="mpc-esc", duration=20.0, backend=loop)
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            simulate("paper-esc-cycles", controller="mpc-esc", duration=20.0, backend=loop)
            times.append(time.perf_counter() - t0)
        return min(times)

    assert best("python") / best("compiled") > 2.0  # measured 3.3-3.7 on the shared machine
