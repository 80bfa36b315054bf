"""`wheelslip tire fit`: the issue's quality/speed benchmark (MF 6.1 forces fitted with MF 5.2),
--fittyp, the fit report, undetermined coefficients, bad data, outliers."""

from __future__ import annotations

import json
import math
import time
import warnings

import numpy as np
import pytest
from test_fit import _rig_data, _start
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.errors import MeasurementError
from wheelslip.tire import load, load_default, save
from wheelslip.tire.fit import as_version, fit_tire
from wheelslip.tire.fitreport import fit_report, write_fit_report
from wheelslip.tire.measured import Measurements, write_measurements

runner = CliRunner()
#: The issue's benchmark: 5 loads x 41 slips x 7 slip angles x 2 cambers, 1 % noise.
LOAD_FACTORS = (0.4, 0.7, 1.0, 1.3, 1.6)
SLIP_ANGLES_DEG = (-10.0, -5.0, -2.0, 0.0, 2.0, 5.0, 10.0)
CAMBERS_DEG = (0.0, 4.0)


@pytest.fixture(scope="module")
def mf61(shared_tires):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load(shared_tires / "MagicFormula61_Paramerters.tir")


def benchmark_data(truth, noise=0.01, seed=0, n_slips=41):
    """kappa sweeps (-0.3..0.3) at each slip angle, load (x FNOMIN) and camber; normal noise of
    ``noise`` x the truth's peak |F| at that load (per channel). Returns (data, exact forces)."""
    loads = truth["FNOMIN"] * np.array(LOAD_FACTORS)
    kap = np.linspace(-0.3, 0.3, n_slips)
    grids = np.meshgrid(loads, kap, np.radians(SLIP_ANGLES_DEG), np.radians(CAMBERS_DEG),
                        indexing="ij")
    fz, kappa, alpha, gamma = (g.ravel() for g in grids)
    exact = truth.forces(fz, kappa, alpha, gamma, 20.0)
    rng = np.random.default_rng(seed)
    noisy = {}
    for f in ("fx", "fy"):
        clean = getattr(exact, f)
        peak = np.array([np.max(np.abs(clean[fz == L])) for L in loads])
        sd = noise * peak[np.searchsorted(loads, fz)]
        noisy[f] = clean + sd * rng.standard_normal(fz.size)
    n = fz.size
    data = Measurements(fz, kappa, alpha, gamma, np.full(n, 20.0), np.full(n, np.nan),
                        noisy["fx"], noisy["fy"], "benchmark")
    return data, exact


def rms_pct_of_peak(tire, data, exact):
    """Per channel: (overall, worst load) RMS of fitted minus exact force, % of the peak |F|."""
    fit = tire.forces(data.fz, data.kappa, data.alpha, data.gamma, data.vx)
    out = {}
    for f in ("fx", "fy"):
        d, e = getattr(fit, f) - getattr(exact, f), getattr(exact, f)
        overall = 100 * math.sqrt(np.mean(d**2)) / np.max(np.abs(e))
        worst = max(100 * math.sqrt(np.mean(d[data.fz == L] ** 2)) / np.max(np.abs(e[data.fz == L]))
                    for L in np.unique(data.fz))
        out[f] = (overall, worst)
    return out


def test_issue_benchmark_mf61_forces_fitted_with_mf52(mf61):
    """The issue's figure: MF 6.1 sample forces, MF 5.2 fit, 2870 points, within 2 % RMS of
    the peak force in under 2 minutes (measured: about 0.4-0.8 % and a few seconds)."""
    data, exact = benchmark_data(mf61)
    assert len(data) == 5 * 41 * 7 * 2
    t0 = time.perf_counter()
    res = fit_tire(as_version(load_default(), 52), data)
    seconds = time.perf_counter() - t0
    assert res.tire.version == "5.2" and seconds < 120.0
    err = rms_pct_of_peak(res.tire, data, exact)
    for f, (overall, worst) in err.items():
        assert overall < 2.0 and worst < 2.0, (f, err)
    # against the noisy data too (what the report shows): noise alone is 1 % of the peak
    rep = fit_report(res.tire, data)
    assert rep.n_loads == 5 and rep.n_cambers == 2
    assert all(r.fx_pct < 2.0 and r.fy_pct < 2.0 for r in rep.loads), rep.loads
    # the start was far: the fit did the work
    before = rms_pct_of_peak(load_default(), data, exact)
    assert before["fx"][0] > 5.0 and before["fy"][0] > 5.0


def test_issue_benchmark_through_the_command(mf61, shared_tires, tmp_path):
    """The same benchmark as a user runs it: the MF 6.1 file itself as the start, --fittyp 52;
    wall time of the whole command (read, fit, .tir, report with figures) under 2 minutes."""
    data, exact = benchmark_data(mf61, seed=1)
    write_measurements(data, tmp_path / "rig.csv")
    out = tmp_path / "fitted.tir"
    t0 = time.perf_counter()
    res = runner.invoke(app, ["tire", "fit", str(tmp_path / "rig.csv"), "--out", str(out),
                              "--fittyp", "52", "--start",
                              str(shared_tires / "MagicFormula61_Paramerters.tir")])
    seconds = time.perf_counter() - t0
    assert res.exit_code == 0, res.output
    assert seconds < 120.0
    assert "MF 5.2 fit of 2870 points (5 loads, 2 cambers)" in res.stdout
    assert len(res.stdout.strip().splitlines()) == 1  # the one-line summary
    fitted = load(out)
    assert fitted.version == "5.2"
    for f, (overall, worst) in rms_pct_of_peak(fitted, data, exact).items():
        assert overall < 2.0 and worst < 2.0, (f, overall, worst)
    rep = tmp_path / "fitted_report"
    names = {p.name for p in rep.iterdir()}
    assert {"fit_report.md", "fit_report.json", "fit_fx_kappa.png", "fit_fy_kappa.png"} <= names
    md = (rep / "fit_report.md").read_text()
    assert md.count("\n| ") >= 5 + 1 + 4  # a row per load, overall, stages
    js = json.loads((rep / "fit_report.json").read_text())
    assert len(js["loads"]) == 5 and js["overall"]["n_points"] == 2870


def test_smaller_benchmark_fits_mf61_with_fittyp_61(mf61):
    # MF 5.2 data (the packaged slick) fitted as MF 6.1 from the MF 5.2 start carried over
    truth = load_default()
    data, exact = benchmark_data(truth, n_slips=21)
    start = as_version(_start(truth, 0.85), 61)
    assert start.version == "6.1"
    res = fit_tire(start, data)
    assert res.tire.version == "6.1"
    for f, (overall, worst) in rms_pct_of_peak(res.tire, data, exact).items():
        assert overall < 1.0 and worst < 1.5, (f, overall, worst)
    assert "one pressure only" in res.undetermined  # MF 6.1 pressure terms: one pressure
    assert "PPX1" in res.undetermined["one pressure only"]


def test_as_version_keeps_the_shared_physics(mf61, tmp_path):
    slick = load_default()
    six = as_version(slick, 61)
    fz, k, a = np.array([2000.0, 4000.0, 6000.0]), 0.05, 0.04
    f52, f61 = slick.forces(fz, k, a), six.forces(fz, k, a)
    # at zero camber MF 6.1 with its extra terms neutral is MF 5.2
    assert np.allclose(f52.fx, f61.fx, rtol=1e-12) and np.allclose(f52.fy, f61.fy, rtol=1e-12)
    assert np.allclose(slick.relaxation_lengths(4000.0), six.relaxation_lengths(4000.0))
    back = as_version(mf61, 52)
    assert back.version == "5.2" and back["PDX1"] == mf61["PDX1"] and back["PKY1"] == mf61["PKY1"]
    assert as_version(slick, 52) is slick
    for t, name in ((six, "six.tir"), (back, "five.tir")):  # both write valid, equal files
        save(t, tmp_path / name)
        assert load(tmp_path / name) == t
    with pytest.raises(MeasurementError, match="--fittyp: expected 52 or 61"):
        as_version(slick, 7)


def test_undetermined_coefficients_are_named_and_kept(mf61):
    start = _start(mf61)
    res = fit_tire(start, _rig_data(mf61, [6000.0]))  # one load, no camber, one pressure
    und = res.undetermined
    assert {"one load only", "no camber sweep", "one pressure only"} <= set(und)
    assert {"PDX2", "PKY2", "PEX2"} <= set(und["one load only"])
    assert {"PDX3", "PKY6", "RBX3"} <= set(und["no camber sweep"])
    for keys in und.values():
        for k in keys:
            assert res.tire[k] == start[k], k
    fitted = {c for s in res.stages for c in s.coefficients}
    assert not fitted & {k for v in und.values() for k in v}
    cambers = fit_tire(start, _rig_data(mf61, [4000.0, 8000.0], gammas=(0.0, 0.06)))
    assert "no camber sweep" not in cambers.undetermined
    assert "fewer than 3 loads" in cambers.undetermined


def test_bad_data_is_one_clear_message(mf61, tmp_path):
    d = _rig_data(mf61, [5000.0, 7000.0])
    pure = (d.kappa == 0.0) & (d.alpha == 0.0)
    no_kx = d.subset((d.alpha != 0.0) | (d.kappa == 0.0))  # no kappa sweep at alpha = 0
    with pytest.raises(MeasurementError, match="no slip sweep: expected at least 5 distinct"):
        fit_tire(mf61, d.subset(pure))
    res = fit_tire(_start(mf61), no_kx)
    assert any("no kappa sweep at alpha = 0" in s for s in res.skipped)
    assert "no kappa sweep at alpha = 0 with fx" in res.undetermined
    # through the command: a single load is said, not silently accepted
    write_measurements(_rig_data(mf61, [6000.0]), tmp_path / "one.csv")
    r = runner.invoke(app, ["tire", "fit", str(tmp_path / "one.csv"), "--out",
                            str(tmp_path / "o.tir"), "--no-plots"])
    assert r.exit_code == 2 and r.stderr.startswith("error: ") and "one load level only" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "o.tir").exists()
    write_measurements(d.subset(pure), tmp_path / "flat.csv")
    r = runner.invoke(app, ["tire", "fit", str(tmp_path / "flat.csv"), "--out",
                            str(tmp_path / "o.tir")])
    assert r.exit_code == 2 and r.stderr.startswith("error: ")
    assert "no longitudinal sweep" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = runner.invoke(app, ["tire", "fit", str(tmp_path / "one.csv"), "--fittyp", "53"])
    assert r.exit_code == 2 and "--fittyp: expected 52 (MF 5.2) or 61" in r.stderr


def test_robust_loss_resists_outliers(mf61):
    d = _rig_data(mf61, [3000.0, 5000.0, 7000.0, 9000.0], noise=0.005, seed=1)
    exact = mf61.forces(d.fz, d.kappa, d.alpha, d.gamma, d.vx)
    rng = np.random.default_rng(5)
    bad = rng.choice(len(d), len(d) // 30, replace=False)  # 3 % gross errors of 0.5 Fz
    fx, fy = d.fx.copy(), d.fy.copy()
    fx[bad] += 0.5 * d.fz[bad] * rng.choice([-1.0, 1.0], bad.size)
    fy[bad] -= 0.5 * d.fz[bad] * rng.choice([-1.0, 1.0], bad.size)
    o = Measurements(d.fz, d.kappa, d.alpha, d.gamma, d.vx, d.pressure, fx, fy, "outliers")
    noise = {f: math.sqrt(np.mean((getattr(d, f) - getattr(exact, f)) ** 2)) for f in ("fx", "fy")}

    def err(res):
        f = res.tire.forces(d.fz, d.kappa, d.alpha, d.gamma, d.vx)
        return {c: math.sqrt(np.mean((getattr(f, c) - getattr(exact, c)) ** 2)) for c in noise}

    robust, plain = err(fit_tire(_start(mf61), o)), err(fit_tire(_start(mf61), o, robust=False))
    for c in noise:
        assert robust[c] < noise[c], (c, robust, noise)  # model error below the noise level
        assert plain[c] > 2.5 * robust[c], (c, plain, robust)  # least squares is pulled


def test_report_panels_per_load_and_camber(mf61, tmp_path):
    data = _rig_data(mf61, [4000.0, 8000.0], gammas=(0.0, 0.05), noise=0.003)
    res = fit_tire(_start(mf61, 0.9), data)
    rep, paths = write_fit_report(res, data, tmp_path / "rep", tmp_path / "f.tir")
    names = [p.name for p in paths]
    assert names[:2] == ["fit_report.md", "fit_report.json"]
    assert {"fit_fx_kappa.png", "fit_fy_kappa.png", "fit_fy_alpha.png"} <= set(names)
    assert [round(r.fz) for r in rep.loads] == [4000, 8000] and rep.n_cambers == 2
    # the per-load RMS are those of the points at that load
    f = res.tire.forces(data.fz, data.kappa, data.alpha, data.gamma, data.vx)
    s = data.fz == 8000.0
    assert rep.loads[1].fy_rms == pytest.approx(math.sqrt(np.mean((f.fy[s] - data.fy[s]) ** 2)))
    assert rep.overall.fx_rms == pytest.approx(res.rms_fx_after)
    import matplotlib.image as mpimg

    img = mpimg.imread(tmp_path / "rep" / "fit_fx_kappa.png")
    assert img.shape[0] > 500 and img.shape[1] > 700  # 2 x 2 panels


def test_blas_runs_single_threaded_during_the_fit_and_is_restored():
    import ctypes

    from wheelslip.tire.fit import _one_blas_thread

    libs = {
        ln.split()[-1] for ln in open("/proc/self/maps") if "numpy.libs" in ln and "openblas" in ln
    }
    if not libs:
        pytest.skip("numpy without a bundled OpenBLAS")
    lib = ctypes.CDLL(sorted(libs)[0])
    get = getattr(lib, "scipy_openblas_get_num_threads64_", None)
    if get is None:
        pytest.skip("unknown OpenBLAS symbol names")
    before = get()
    with _one_blas_thread():
        assert get() == 1
    assert get() == before
