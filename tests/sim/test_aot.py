"""The kernels built ahead of time (``wheelslip._aot``, :mod:`wheelslip.aot`): the installation
builds them from this source, a run through them equals numba's own compilation bit for bit
(closed loop on MF 5.2 and MF 6.1, a four-motor car, the tire API), a call they cannot take goes
to numba, and a run calls no numba compilation at all."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wheelslip import aot
from wheelslip.bench import mf61_bench_tire
from wheelslip.setup.config import load_config
from wheelslip.sim.runner import simulate
from wheelslip.tire import kernel as K
from wheelslip.tire import load_default, save

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
built = pytest.mark.skipif(any(aot.extension(p) is None for p in aot.EXTENSIONS),
                           reason="wheelslip._aot not built from this source")


@pytest.fixture(autouse=True)
def _own_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("WHEELSLIP_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))


class numba_only:
    """Within: every entry point calls numba's dispatcher (the extension turned off)."""

    def __enter__(self):
        self.old = os.environ.get(aot.ENV)
        os.environ[aot.ENV] = "0"
        aot.reset()

    def __exit__(self, *exc):
        if self.old is None:
            del os.environ[aot.ENV]
        else:
            os.environ[aot.ENV] = self.old
        aot.reset()


def test_the_installation_built_the_extension_from_this_source():
    if os.environ.get(aot.ENV) == "0":
        pytest.skip(f"{aot.ENV}=0")
    for part, name in aot.EXTENSIONS.items():
        try:
            mod = importlib.import_module(name)
        except ImportError:
            pytest.fail(f"{name} is missing: `pip install -e .` builds it (setup.py)")
        if mod.source_stamp() != aot.source_stamp():
            pytest.skip(f"{name} was built from other source: `pip install -e .` again")
        assert aot.extension(part) is mod
    for name in aot.REGISTRY:
        assert callable(getattr(aot.extension(aot.part_of(name)), name)), name


def mf61_config(tmp_path):
    tir = tmp_path / "mf61.tir"
    save(mf61_bench_tire(), tir)
    cfg = load_config()
    return type(cfg).model_validate({**cfg.model_dump(), "tire": {"file": str(tir)}})


def channels(res) -> np.ndarray:
    return np.column_stack([res[c] for c in res.channels])


@built
@pytest.mark.parametrize("case", ["mf52", "mf61", "four-motor"])
def test_a_run_equals_numbas_own_compilation(case, tmp_path):
    if case == "mf61":
        args = dict(scenario="paper-tuning-manoeuvre", controller="mpc-esc",
                    config=mf61_config(tmp_path), duration=6.0)
    elif case == "four-motor":
        args = dict(scenario="launch", controller="mpc-esc",
                    config=load_config(EXAMPLES / "fs_4wd_car.toml"))
    else:
        args = dict(scenario="paper-braking-mu-drop", controller="pid-smc")
    ahead = simulate(**args)
    with numba_only():
        jit = simulate(**args)
    assert ahead.meta["loop"] == jit.meta["loop"] == "compiled, C controller"
    assert list(ahead.channels) == list(jit.channels)
    np.testing.assert_array_equal(channels(ahead), channels(jit))


@built
@pytest.mark.parametrize("version", ["mf52", "mf61"])
def test_the_tire_api_equals_numbas_own_compilation(version):
    tire = load_default() if version == "mf52" else mf61_bench_tire()
    rng = np.random.default_rng(3)
    fz, kappa = rng.uniform(500, 8000, 400), rng.uniform(-0.4, 0.4, 400)
    alpha, omega = rng.uniform(-0.2, 0.2, 400), rng.uniform(10, 200, 400)

    def evaluate():
        f = tire.forces(fz, kappa, alpha)
        return (f.fx, f.fy, f.my, *tire.peak_friction(fz),
                tire.slip_stiffness(fz), tire.cornering_stiffness(fz), *tire.relaxation_lengths(fz),
                tire.effective_rolling_radius(fz, omega), tire.on_road(0.7).fx_pure(fz, kappa))

    ahead = evaluate()
    with numba_only():
        jit = evaluate()
    for a, b in zip(ahead, jit, strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_call_the_extension_cannot_take_goes_to_numba():
    entry = K._ARRAY_ENTRIES[0]
    p = load_default().packed[None, :]
    pts = np.linspace(0.0, 1.0, 20)
    fz = 4000.0 + pts
    out = np.empty((1, 20)), np.empty((1, 20))
    ok = (p, fz, pts, pts, pts, 20.0 + pts, *out)
    entry(*ok)  # resolves the extension (or numba)
    if entry._check is not None:
        assert entry._check(ok)
        strided = np.linspace(0.0, 1.0, 40)[::2]
        for bad in [(p, fz, strided, *ok[3:]),  # strided: the extension would read it dense
                    (p, fz.astype(np.float32), *ok[2:]),  # another dtype
                    (p, fz, pts, pts, pts, 20.0 + pts, out[0], out[1][:, ::-1]),
                    (p, fz, pts, pts, pts, 20.0 + pts, *out, 1),  # an argument too many
                    ]:
            assert not entry._check(bad)
        ro = out[0].copy()
        ro.flags.writeable = False
        assert not entry._check((*ok[:6], ro, out[1]))  # an output must be writable
        assert entry._check((p.copy(), *ok[1:]))  # an input may be writable or not
    # whichever runs, a strided input gives the numbers of its contiguous copy
    strided = np.linspace(0.0, 1.0, 40)[::2]
    a, b = (np.empty((1, 20)), np.empty((1, 20))), (np.empty((1, 20)), np.empty((1, 20)))
    K.combined_forces_batch(p, fz, strided, pts, pts, 20.0 + pts, *a)
    K.combined_forces_batch(p, fz, strided.copy(), pts, pts, 20.0 + pts, *b)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_scalar_arguments_are_checked_by_kind():
    check = aot._checker("f8(i8, f8, b1)")
    assert check((1, 2.0, True)) and check((np.int64(1), np.float64(2.0), np.bool_(False)))
    assert not check((True, 2.0, True))  # a bool is not an integer here
    assert not check((1, 2, True))  # nor an int a double (numba would compile an int version)
    assert not check((1.0, 2.0, True)) and not check((1, 2.0))
    assert not check((np.int32(1), 2.0, True)) and not check((1, np.float32(2.0), True))


@built
def test_a_run_imports_no_numba(tmp_path):
    """Every function a run calls from Python is in the extension, so numba is not even
    imported: the default car, an MF 6.1 tire, a four-motor car, the Python reference loop and
    the tire report."""
    tir = tmp_path / "mf61.tir"
    save(mf61_bench_tire(), tir)
    code = f"""
import sys
from pathlib import Path
from wheelslip.setup.config import load_config
from wheelslip.sim.runner import simulate
from wheelslip.tire.report import tire_report
cfg = load_config()
mf61 = type(cfg).model_validate({{**cfg.model_dump(), "tire": {{"file": {str(tir)!r}}}}})
simulate("paper-braking-mu-drop", controller="mpc-esc", duration=2.0)
simulate("paper-braking-mu-drop", controller="pid-smc", duration=2.0, backend="python")
simulate("paper-tuning-manoeuvre", controller="mpc-esc", config=mf61, duration=2.0)
simulate("launch", controller="mpc-esc", duration=2.0,
         config=load_config(Path({str(EXAMPLES)!r}) / "fs_4wd_car.toml"))
tire_report(mf61.make_tire())
print(sorted(m for m in sys.modules if m.split(".")[0] in ("numba", "llvmlite")))
"""
    env = {**os.environ, "WHEELSLIP_CACHE_DIR": str(tmp_path / "cache")}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       check=True)
    assert r.stdout.strip().splitlines()[-1] == "[]"


def test_the_first_use_binds_every_declaration_to_numba():
    """What numba compiles sees only numba's objects: after the first use, no module of the
    package holds a declaration (wheelslip.jit) any more."""
    from wheelslip import jit

    K.combined_forces.py_func  # noqa: B018 - an attribute: numba in use
    assert jit._ready
    left = [f"{name}.{attr}" for name, mod in list(sys.modules.items())
            if name.startswith("wheelslip.") and mod is not None
            for attr, v in vars(mod).items() if isinstance(v, jit.Lazy)]
    assert left == []


def test_a_plant_step_checks_arrays_replaced_since_the_reset():
    """Plant.step calls the extension unchecked while its arrays are the ones the reset checked;
    a state replaced between steps (here a copy) goes through the checked entry, same numbers."""
    from wheelslip.scenarios import get_scenario
    from wheelslip.setup import resolve
    from wheelslip.signals import PlantInput
    from wheelslip.sim.runner import build_plant

    def run(replace: bool) -> np.ndarray:
        plant = build_plant(resolve(load_config(), get_scenario("paper-esc-cycles")))
        plant.reset(vx0=20.0, seed=0)
        u = PlantInput(motor_torque=200.0, steering=0.005)
        for k in range(200):
            if replace and k % 7 == 3:
                plant.state = plant.state.copy()
            plant.step(u)
        return plant.state.copy()

    np.testing.assert_array_equal(run(False), run(True))
