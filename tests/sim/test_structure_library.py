"""One C library per controller structure: the simulator's run-time-parameter build of the
generated C reads every non-structural constant from the parameters each run sets, so
configurations that differ in their numbers share one library, and each run still equals its
own Python run bit for bit (a constant read from the wrong place, or one left compiled in,
would give the library's first configuration's number instead)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wheelslip.codegen import find_compiler
from wheelslip.codegen.generate import generate, generate_runtime, runtime_params
from wheelslip.control.stack import controller_params
from wheelslip.setup import controller_config_for
from wheelslip.setup.config import load_config
from wheelslip.sim import c_controller
from wheelslip.sim.runner import simulate

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
needs_cc = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


@pytest.fixture(autouse=True)
def _own_cache(tmp_path_factory, monkeypatch):
    """C libraries built into a cache of this test session."""
    monkeypatch.setenv("WHEELSLIP_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))


def changed(base=None, **sections):
    """``base`` (default: the package's configuration) with ``controller.SECTION`` fields set."""
    cfg = load_config(base)
    d = cfg.model_dump()
    for sec, values in sections.items():
        d["controller"][sec].update(values)
    return type(cfg).model_validate(d)


#: One changed number per block of each controller (and every block at once), all within one
#: structure: a parameter read wrongly gives another configuration's number.
VARIANTS = {
    "mpc-esc": [dict(mpc={"P": 120.0, "Q": 700.0}), dict(esc={"normalised_gain": 0.4}),
                dict(supervisor={"torque_deadband": 3.0}),
                dict(lateral={"a_kappa": 2.0, "a_0": 9.0}),
                dict(mpc={"P": 120.0}, esc={"normalised_gain": 2.0},
                     stability={"yaw_rate_tolerance": 0.05})],
    "pid-smc": [dict(pid={"kp": 40.0}), dict(smc={"U0": 0.7}),
                dict(pid={"kp": 40.0, "ki": 900.0}, smc={"U0": 0.7})],
    "mpc": [dict(mpc={"N": 400}), dict(supervisor={"kappa_fixed": 0.07})],
    "pid": [dict(pid={"kd": 0.5}), dict(supervisor={"kappa_fixed": 0.07})],
}


def _cases():
    for name, variants in VARIANTS.items():
        for i, v in enumerate(variants):
            yield pytest.param(name, v, id=f"{name}-{i}")


def assert_same(a, b):
    assert list(a.channels) == list(b.channels)
    for ch in a.channels:
        np.testing.assert_array_equal(a[ch], b[ch], err_msg=ch)


def _valid(sections):
    try:
        return changed(**sections)
    except Exception as err:  # a field name the configuration does not have
        pytest.fail(f"variant {sections}: {err}")


@needs_cc
@pytest.mark.parametrize("name, sections", list(_cases()))
def test_configurations_differing_in_numbers_share_a_library_and_equal_python(name, sections):
    scenario = "paper-esc-cycles" if name in ("mpc-esc", "pid-smc") else "paper-braking-mu-drop"
    base, other = load_config(), _valid(sections)
    keys = set()
    for cfg in (base, other):
        ccfg = controller_config_for(cfg)
        rp = runtime_params(controller_params(name, ccfg))
        keys.add(c_controller.structure_key(rp, find_compiler()))
        cl = simulate(scenario, controller=name, config=cfg, duration=6.0, backend="compiled")
        py = simulate(scenario, controller=name, config=cfg, duration=6.0, backend="python")
        assert cl.meta["loop"] == "compiled, C controller"
        assert_same(cl, py)
        if cfg is base:
            first = cl
    assert len(keys) == 1  # one library for both
    assert any(not np.array_equal(first[ch], cl[ch], equal_nan=True) for ch in cl.channels), (
        "the changed number changed nothing: the test would not see a wrong read")


@needs_cc
def test_one_library_serves_several_cars_in_one_process():
    """The example cars share the default's structure where their delay lines agree; every run
    equals its Python run, whichever car's parameters the library held before."""
    cars = [None, *(EXAMPLES / f"{c}.toml" for c in ("gt_car", "light_car", "heavy_car"))]
    for _ in range(2):  # again in another order of the parameters set
        for car in cars:
            cfg = load_config(car)
            cl = simulate("launch", controller="mpc-esc", config=cfg, duration=3.0)
            py = simulate("launch", controller="mpc-esc", config=cfg, duration=3.0,
                          backend="python")
            assert cl.meta["loop"] == "compiled, C controller"
            assert_same(cl, py)
        cars.reverse()


def test_the_library_text_depends_on_the_structure_only(tmp_path):
    """The run-time-parameter sources of two configurations of one structure are the same bytes
    (so the library the cache key names is the library either would build); the export's are
    not, and carry no ``s->prm``."""
    a = controller_config_for(load_config())
    b = controller_config_for(_valid(dict(mpc={"P": 120.0, "N": 300}, esc={"normalised_gain": 0.4},
                                           pid={"kp": 40.0}, supervisor={"torque_deadband": 3.0})))
    for name in ("mpc-esc", "mpc", "pid-smc", "pid"):
        ra = generate_runtime(controller_params(name, a), tmp_path / f"{name}-a", key="k")
        rb = generate_runtime(controller_params(name, b), tmp_path / f"{name}-b", key="k")
        assert ra.structure() == rb.structure() and ra.values != rb.values
        for f in ("wheelslip_ctrl.h", "wheelslip_ctrl.c", "wheelslip_bench.c", "manifest.json"):
            assert (tmp_path / f"{name}-a" / f).read_bytes() == (
                tmp_path / f"{name}-b" / f).read_bytes(), (name, f)
        generate(a, tmp_path / f"{name}-export", controller=name)
        text = (tmp_path / f"{name}-export" / "wheelslip_ctrl.c").read_text()
        assert "s->prm" not in text and "#define WSC_TS WS_C(0.005)" in text
        rt = (tmp_path / f"{name}-a" / "wheelslip_ctrl.c").read_text()
        assert "#define WSC_TS (s->prm.TS)" in rt


def test_parameters_keep_their_kinds():
    rp = runtime_params(controller_params("mpc-esc", controller_config_for(load_config())))
    kinds = dict(rp.fields)
    values = dict(zip((f for f, _ in rp.fields), rp.values, strict=True))
    assert kinds["HOLD_SAMPLES"] == "int" and isinstance(values["HOLD_SAMPLES"], int)
    assert kinds["TS"] == "real" and values["TS"] == 0.005
    assert ("WSC_MPC_N_PREVIEW", "32") in rp.structural  # a dimension of the gain table
    assert rp.gain_row == 6 + 0 + 32 and len(rp.gains) == rp.gain_row
