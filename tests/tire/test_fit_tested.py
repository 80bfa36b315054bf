"""`wheelslip tire fit` writes the tested tire: FNOMIN, ranges, speed, pressure from the data,
dimensions from the options, the optimal slip right and reported with its band, MF 5.2 fits
of pressure data, bad options."""

from __future__ import annotations

import time
import warnings

import numpy as np
import pytest
from test_fit import _rig_data, _start
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.errors import MeasurementError
from wheelslip.tire import fit as F
from wheelslip.tire import load, load_default
from wheelslip.tire import tested as T
from wheelslip.tire.fit import _level_weights, as_version, fit_tire
from wheelslip.tire.fitreport import fit_report
from wheelslip.tire.measured import Measurements, write_measurements
from wheelslip.tire.optimal import optimal_slip

runner = CliRunner()
LOAD_FACTORS = (0.5, 1.0, 1.5, 2.0)


@pytest.fixture(scope="module")
def mf61(shared_tires):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load(shared_tires / "MagicFormula61_Paramerters.tir")


def rig_case(truth, noise=0.02, seed=0):
    """A rig grid of ``truth`` at 0.5, 1, 1.5, 2 FNOMIN: kappa sweeps (51 slips, -0.3..0.3) at
    7 slip angles (-6..6 deg), alpha sweeps (49 angles, -12..12 deg) at 5 slips; normal noise of
    ``noise`` x the peak |F| at that load, per channel. Returns (data, exact forces)."""
    loads = truth["FNOMIN"] * np.array(LOAD_FACTORS)
    rows = []
    for fz in loads:
        for a in np.radians([-6.0, -3.0, -1.0, 0.0, 1.0, 3.0, 6.0]):
            rows += [(fz, k, a) for k in np.linspace(-0.3, 0.3, 51)]
        for k in (0.0, -0.1, -0.05, 0.05, 0.1):
            rows += [(fz, k, a) for a in np.radians(np.linspace(-12.0, 12.0, 49))]
    fz, kap, alp = (np.array(c) for c in zip(*rows, strict=True))
    n = fz.size
    exact = truth.forces(fz, kap, alp, 0.0, 20.0)
    rng = np.random.default_rng(seed)
    noisy = {}
    for f in ("fx", "fy"):
        c = getattr(exact, f)
        peak = np.array([np.max(np.abs(c[fz == L])) for L in loads])
        noisy[f] = c + noise * peak[np.searchsorted(loads, fz)] * rng.standard_normal(n)
    data = Measurements(fz, kap, alp, np.zeros(n), np.full(n, 20.0), np.full(n, np.nan),
                        noisy["fx"], noisy["fy"], "rig")
    return data, exact


def test_nominal_load_is_the_median_tested_level():
    assert T.nominal_load(np.repeat([3376.0, 6752.0, 10128.0, 13504.0], 3)) == 6752.0
    assert T.nominal_load(np.array([2000.0, 4000.0, 6000.0, 4010.0])) == pytest.approx(4005.0)
    assert T.nominal_load(np.array([3000.0, 5000.0, 7000.0, 9000.0])) == 5000.0


def test_written_tir_describes_the_tested_tire(mf61, tmp_path):
    data = _rig_data(mf61, mf61["FNOMIN"] * np.array(LOAD_FACTORS), noise=0.005, seed=2)
    exact = mf61.forces(data.fz, data.kappa, data.alpha, data.gamma, data.vx)
    write_measurements(data, tmp_path / "rig.csv")
    out = tmp_path / "f.tir"
    r = runner.invoke(app, ["tire", "fit", str(tmp_path / "rig.csv"), "--out", str(out),
                            "--radius", "0.3", "--width", "0.25", "--fittyp", "61",
                            "--no-plots"])
    assert r.exit_code == 0, r.output
    # what no option set and the data cannot give is named, in one line
    warn = [ln for ln in r.stderr.splitlines() if ln.startswith("warning: ")]
    assert len(warn) == 1 and "RIM_RADIUS 0.2286 m (--rim-radius)" in warn[0], r.stderr
    assert "NOMPRES 220 kPa (no pressure column)" in warn[0]
    assert "UNLOADED_RADIUS" not in warn[0] and "WIDTH" not in warn[0]
    t = load(out)
    assert t.version == "6.1" and t["FNOMIN"] == 6752.0 and load_default()["FNOMIN"] == 4000.0
    assert (t.extra["FZMIN"], t.extra["FZMAX"]) == (3376.0, 13504.0)
    assert (t.extra["KPUMIN"], t.extra["KPUMAX"]) == pytest.approx((-0.3, 0.3))
    assert (t.extra["ALPMIN"], t.extra["ALPMAX"]) == pytest.approx((-0.25, 0.25))
    assert (t.extra["CAMMIN"], t.extra["CAMMAX"]) == (0.0, 0.0)
    assert t["LONGVL"] == 20.0 and t.r0 == 0.3 and t.extra["WIDTH"] == 0.25
    text = out.read_text()
    assert "$   FNOMIN = 6752: data: median of the 4 load levels 3376, 6752, 10128, 13504 N" in text
    assert "$   UNLOADED_RADIUS = 0.3: --radius" in text
    assert "$   RIM_RADIUS = 0.2286: start file (no --rim-radius)" in text
    # fitted at that FNOMIN, the file still reaches the noise level in Fx; in Fy the
    # combined-slip stage stops at 1.09 x the noise on these sweeps up to 2 FNOMIN, at
    # FNOMIN 4000 N as at 6752 N (measured: the same RMS to 1e-6)
    f = t.forces(data.fz, data.kappa, data.alpha, data.gamma, data.vx)
    for c, limit in (("fx", 1.02), ("fy", 1.12)):
        noise = np.sqrt(np.mean((getattr(exact, c) - getattr(data, c)) ** 2))
        assert np.sqrt(np.mean((getattr(f, c) - getattr(data, c)) ** 2)) < limit * noise, c
    # the car's own loads are inside the file's range: tire report's check passes there
    r = runner.invoke(app, ["tire", "report", str(out), "--loads", "3600,5500",
                            "--out", str(tmp_path / "rep"), "--no-plots"])
    assert r.exit_code == 0 and "checks passed" in r.stdout, r.output


def test_a_fit_at_another_fnomin_gives_the_truths_forces(mf61):
    data = _rig_data(mf61, mf61["FNOMIN"] * np.array(LOAD_FACTORS))
    tested = T.tested_tire(_start(mf61, 0.9), data, fnomin=5000.0)
    assert tested.tire["FNOMIN"] == 5000.0 and tested.sources["FNOMIN"] == "--fnomin"
    res = fit_tire(tested.tire, tested.data)
    assert res.tire["FNOMIN"] == 5000.0 and res.tire["PDX1"] != pytest.approx(mf61["PDX1"])
    f = res.tire.forces(data.fz, data.kappa, data.alpha, data.gamma, data.vx)
    # noise-free data: the same forces as the truth (FNOMIN only renames the coefficients)
    assert np.sqrt(np.mean((f.fx - data.fx) ** 2)) < 0.002 * np.max(np.abs(data.fx))
    assert np.sqrt(np.mean((f.fy - data.fy) ** 2)) < 0.002 * np.max(np.abs(data.fy))


def test_optimal_slip_of_the_rig_case(mf61):
    """MF 6.1 sample's forces on the rig grid, 2 % noise, fitted as MF 5.2 from the packaged
    slick: the optimal slip within 0.2 pp of the truth at 0.5-2 FNOMIN and road friction
    0.4-1.0, force RMS within 2 % of the peak; the report's band covers the truth."""
    data, exact = rig_case(mf61, seed=2)
    t0 = time.perf_counter()
    tested = T.tested_tire(load_default(), data)
    res = fit_tire(tested.tire, tested.data)
    assert time.perf_counter() - t0 < 60.0
    loads = mf61["FNOMIN"] * np.array([0.5, 0.75, 1.0, 1.25, 1.5, 2.0])
    for mu in (0.4, 0.7, 1.0):
        err = optimal_slip(res.tire, loads, mu).kappa_iso - optimal_slip(mf61, loads, mu).kappa_iso
        assert np.max(np.abs(err)) < 0.002, (mu, err)
    f = res.tire.forces(data.fz, data.kappa, data.alpha, data.gamma, data.vx)
    for c in ("fx", "fy"):
        e = getattr(exact, c)
        assert np.sqrt(np.mean((getattr(f, c) - e) ** 2)) < 0.02 * np.max(np.abs(e)), c
    fxall = next(s for s in res.stages if s.name == "fxall")
    rep = fit_report(res.tire, data, fxall.coefficients, pure_only=False)
    truth = optimal_slip(mf61, [o.fz for o in rep.optimum]).kappa_iso
    assert len(rep.optimum) == 4
    for o, k in zip(rep.optimum, truth, strict=True):
        # a 95 % band: within 1.5 bands (3 standard deviations) at each of the 4 loads
        assert 0.0005 < o.band < 0.005 and abs(o.kappa_opt - k) < 1.5 * o.band, (o, k)


FX_STAGES = ("fx0", "fx", "fxall")  # Fx does not depend on the lateral coefficients


def test_level_weights_follow_each_load_levels_noise():
    """Residuals of two load levels with noise 1 and 4: weights in the ratio 4 to 1, mean
    square 1; one level: no weights."""
    rng = np.random.default_rng(0)
    fz = np.repeat([3000.0, 6000.0], 400)
    r = rng.standard_normal(800) * np.where(fz > 4000.0, 4.0, 1.0)
    n = fz.size
    m = Measurements(fz, np.zeros(n), np.zeros(n), np.zeros(n), np.full(n, 20.0),
                     np.full(n, np.nan), r, None, "w")
    w = _level_weights(r, m, load_default())
    assert w is not None and np.mean(w * w) == pytest.approx(1.0)
    assert w[0] / w[-1] == pytest.approx(4.0, rel=0.15) and np.ptp(w[:400]) == 0.0
    one = m.subset(fz < 4000.0)
    assert _level_weights(r[:400], one, load_default()) is None


def test_slip_stiffness_starts_leave_the_wrong_minimum(mf61):
    """Seed 5 of the rig case: from the packaged slick one start ended in the minimum of the
    other sign (PKX2 +35, PKX3 -0.43: the truth's Kx at the four tested loads, another
    between them; 0.27 pp off at 0.75 FNOMIN, mu 1). The starts over PKX3 find the truth's
    (PKX2 -27, PKX3 0.86) by the data cost alone; measured 0.16 pp at worst."""
    data, _ = rig_case(mf61, seed=5)
    tested = T.tested_tire(load_default(), data)
    res = fit_tire(tested.tire, tested.data, stages=FX_STAGES)
    assert res.tire["PKX2"] < 0.0 < res.tire["PKX3"], (res.tire["PKX2"], res.tire["PKX3"])
    loads = mf61["FNOMIN"] * np.linspace(0.5, 2.0, 13)
    err = [optimal_slip(res.tire, loads, mu).kappa_iso - optimal_slip(mf61, loads, mu).kappa_iso
           for mu in (0.4, 0.7, 1.0)]
    assert np.max(np.abs(err)) < 0.0018, err
    saved = F.KX_STARTS
    try:  # without them the same fit ends in the other minimum
        F.KX_STARTS = ()
        res1 = fit_tire(tested.tire, tested.data, stages=FX_STAGES)
    finally:
        F.KX_STARTS = saved
    assert res1.tire["PKX2"] > 0.0
    assert np.max(np.abs(optimal_slip(res1.tire, loads).kappa_iso
                         - optimal_slip(mf61, loads).kappa_iso)) > 0.002


def test_curvature_asymmetry_starts_leave_the_wrong_minimum(shared_tires):
    """The MF 5.2 sample's rig case, seed 12, from the packaged slick: without the PEX4 starts
    the fit ends at PEX4 +1.19 against the truth's -1.7 (the driving side's curvature factor
    1 - PEX4 near 0; 0.71 pp off, Fx 0.64 % of the peak off the truth, measured). With them it
    ends where the fit from the true tire ends (PEX4 -1.74; 0.167 pp at worst, measured)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mf52 = load(shared_tires / "MagicFormula52_Paramerters.tir")
    data, _ = rig_case(mf52, seed=12)
    tested = T.tested_tire(load_default(), data)
    loads = mf52["FNOMIN"] * np.linspace(0.5, 2.0, 13)

    def worst(tire):
        return max(np.max(np.abs(optimal_slip(tire, loads, mu).kappa_iso
                                 - optimal_slip(mf52, loads, mu).kappa_iso))
                   for mu in (0.4, 0.7, 1.0))

    res = fit_tire(tested.tire, tested.data, stages=FX_STAGES)
    assert -3.0 < res.tire["PEX4"] < -1.0 and worst(res.tire) < 0.002, res.tire["PEX4"]
    saved = F.EX_STARTS
    try:  # without them the same fit ends in the wrong minimum
        F.EX_STARTS = ()
        res1 = fit_tire(tested.tire, tested.data, stages=FX_STAGES)
    finally:
        F.EX_STARTS = saved
    assert res1.tire["PEX4"] > 0.5 and worst(res1.tire) > 0.005, res1.tire["PEX4"]


def test_slip_stiffness_starts_need_four_loads(mf61):
    """With three load levels PKX1-3 interpolate the levels' Kx exactly: no further starts
    (the fit is the one without them, to the bit); with four they run."""
    data = _rig_data(mf61, mf61["FNOMIN"] * np.array([0.5, 1.25, 2.0]), noise=0.01, seed=1)
    tested = T.tested_tire(load_default(), data)
    saved = F.KX_STARTS
    try:
        F.KX_STARTS = ()
        without = fit_tire(tested.tire, tested.data, stages=("fx0",))
    finally:
        F.KX_STARTS = saved
    res = fit_tire(tested.tire, tested.data, stages=("fx0",))
    assert res.tire.packed.tolist() == without.tire.packed.tolist()
    assert res.stages[0].nfev == without.stages[0].nfev
    data4 = _rig_data(mf61, mf61["FNOMIN"] * np.array(LOAD_FACTORS), noise=0.01, seed=1)
    tested4 = T.tested_tire(load_default(), data4)
    res4 = fit_tire(tested4.tire, tested4.data, stages=("fx0",))
    try:
        F.KX_STARTS = ()
        without4 = fit_tire(tested4.tire, tested4.data, stages=("fx0",))
    finally:
        F.KX_STARTS = saved
    assert res4.stages[0].nfev > without4.stages[0].nfev


def test_optimal_slip_over_six_noise_seeds(mf61):
    """The rig case, noise seeds 0-5, fitted from the packaged slick (the longitudinal stages
    only: Fx does not depend on the lateral coefficients): the optimal slip within 0.2 pp at
    0.5-2 FNOMIN (13 loads) and road friction 0.4-1.0 for at least 5 of the 6 (measured: 5 of
    6, seed 1 0.235 pp, in the other minimum of Kx's load terms by a lower data cost; before
    the level weights and the slip stiffness' starts 4 of 6, worst 0.27 pp), Fx RMS against
    the truth below 0.3 % of the peak (measured at most 0.16 %)."""
    loads = mf61["FNOMIN"] * np.linspace(0.5, 2.0, 13)
    worst = []
    for seed in range(6):
        data, exact = rig_case(mf61, seed=seed)
        tested = T.tested_tire(load_default(), data)
        res = fit_tire(tested.tire, tested.data, stages=FX_STAGES)
        err = [optimal_slip(res.tire, loads, mu).kappa_iso
               - optimal_slip(mf61, loads, mu).kappa_iso for mu in (0.4, 0.7, 1.0)]
        worst.append(float(np.max(np.abs(err))))
        fx = res.tire.forces(data.fz, data.kappa, data.alpha, data.gamma, data.vx).fx
        assert np.sqrt(np.mean((fx - exact.fx) ** 2)) < 0.003 * np.max(np.abs(exact.fx))
    w = np.array(worst)
    assert np.sum(w < 0.002) >= 5 and np.max(w) < 0.0026, w


@pytest.mark.slow
def test_optimal_slip_over_noise_seeds(mf61):
    """The same case over 6 noise seeds, fitted from the packaged slick and, as the bound the
    noise sets, from the true tire itself. Measured over 10 seeds: from the slick 8 of 10
    within 0.2 pp at every load and friction (worst 0.27 pp at FNOMIN, mu 1), from the truth
    9 of 10 (worst 0.21 pp at 0.5 FNOMIN): 0.2 pp at every load is at the noise limit of this
    grid. Asserted: the spread over seeds (RMS) per load, below 0.2 pp from the slick and
    below 0.15 pp from the truth."""
    loads = mf61["FNOMIN"] * np.array([0.5, 0.75, 1.0, 1.5, 2.0])
    errs: dict[str, list] = {"slick": [], "truth": []}
    for seed in range(6):
        data, _ = rig_case(mf61, seed=seed)
        for name, start in (("slick", load_default()), ("truth", mf61)):
            tested = T.tested_tire(start, data)
            res = fit_tire(tested.tire, tested.data)
            errs[name].append(optimal_slip(res.tire, loads).kappa_iso
                              - optimal_slip(mf61, loads).kappa_iso)
    rms = {k: np.sqrt(np.mean(np.array(v) ** 2, axis=0)) for k, v in errs.items()}
    assert np.all(rms["slick"] < 0.002) and np.all(rms["truth"] < 0.0015), rms


@pytest.mark.slow
def test_optimal_slip_bound_over_twenty_seeds(mf61):
    """The 0.2 pp target over 20 noise seeds at 13 loads 0.5-2 FNOMIN and road friction 0.4,
    0.7, 1.0, from the packaged slick (the longitudinal stages). Measured: 18 of 20 within
    0.2 pp everywhere (seed 1 0.235 pp at 1.75 FNOMIN, in the other minimum of Kx's load terms
    by a lower data cost; seed 15 0.255 pp at 2 FNOMIN), the same 18 and the same errors when
    started from the true tire itself (the noise bound of this grid); before the level weights
    and the slip stiffness' starts 13 of 20 from the slick (worst 0.31 pp) and 17 of 20 from
    the truth. Fx RMS against the truth at most 0.16 % of the peak. 1-3 minutes."""
    loads = mf61["FNOMIN"] * np.linspace(0.5, 2.0, 13)
    worst = []
    for seed in range(20):
        data, exact = rig_case(mf61, seed=seed)
        tested = T.tested_tire(load_default(), data)
        res = fit_tire(tested.tire, tested.data, stages=FX_STAGES)
        err = [optimal_slip(res.tire, loads, mu).kappa_iso
               - optimal_slip(mf61, loads, mu).kappa_iso for mu in (0.4, 0.7, 1.0)]
        worst.append(float(np.max(np.abs(err))))
        fx = res.tire.forces(data.fz, data.kappa, data.alpha, data.gamma, data.vx).fx
        assert np.sqrt(np.mean((fx - exact.fx) ** 2)) < 0.0025 * np.max(np.abs(exact.fx))
    w = np.array(worst)
    assert np.sum(w < 0.002) >= 18 and np.max(w) < 0.0027, w


def test_mf52_and_mf61_fits_of_pressure_data(mf61, shared_tires, tmp_path):
    data = _rig_data(mf61, [4000.0, 7000.0], noise=0.003, pressures=(2.2e5, 2.6e5))
    write_measurements(data, tmp_path / "p.csv")
    start = str(shared_tires / "MagicFormula61_Paramerters.tir")
    out52, out61 = tmp_path / "f52.tir", tmp_path / "f61.tir"
    r = runner.invoke(app, ["tire", "fit", str(tmp_path / "p.csv"), "--fittyp", "52", "--start",
                            start, "--out", str(out52), "--no-plots"])
    assert r.exit_code == 0, r.output
    assert ("warning: MF 5.2 has no inflation pressure: fitted at the data's 220 kPa, 248 points "
            "at other pressures left out") in r.stderr
    assert "MF 5.2 fit of 248 points" in r.stdout
    assert "Start: MagicFormula61_Paramerters.tir (MF 6.1) carried over to MF 5.2" in (
        out52.read_text())
    r = runner.invoke(app, ["tire", "fit", str(tmp_path / "p.csv"), "--fittyp", "52", "--start",
                            start, "--pressure", "260000", "--out", str(out52), "--no-plots"])
    assert r.exit_code == 0 and "fitted at the data's 260 kPa" in r.stderr, r.output
    r = runner.invoke(app, ["tire", "fit", str(tmp_path / "p.csv"), "--fittyp", "61", "--start",
                            start, "--out", str(out61), "--no-plots"])
    assert r.exit_code == 0 and "MF 6.1 fit of 496 points" in r.stdout, r.output
    t61 = load(out61)
    assert t61["NOMPRES"] == 2.2e5 and t61.extra["PRESMAX"] == 2.6e5
    # the library's own refusal names the fit's version, not the start file's
    with pytest.raises(MeasurementError) as e:
        fit_tire(as_version(mf61, 52), data)
    msg = str(e.value)
    assert "the fit is MF 5.2 (start tire 'MagicFormula61_Paramerters.tir' as MF 5.2)" in msg


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--fnomin", "-5"], "--fnomin: expected 100-100000 N, got -5.0"),
        (["--radius", "33"], "--radius: expected 0.05-2 m, got 33.0"),
        (["--radius", "0.3", "--rim-radius", "0.35"], "--rim-radius: expected below the unloaded"),
        (["--fittyp", "52", "--pressure", "3e5"], "--pressure: an MF 5.2 fit has no inflation"),
        (["--stages", "fx0,peak"], "--stages: unknown stage 'peak'"),
    ],
)
def test_bad_options_are_one_line(mf61, tmp_path, args, needle):
    write_measurements(_rig_data(mf61, [4000.0, 7000.0]), tmp_path / "d.csv")
    out = tmp_path / "o.tir"
    r = runner.invoke(app, ["tire", "fit", str(tmp_path / "d.csv"), "--out", str(out), *args])
    assert r.exit_code == 2, r.output
    assert r.stderr.startswith("error: ") and needle in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()


@pytest.mark.parametrize("which", ["slick", "mf61"])
def test_renormalised_keeps_what_the_fit_does_not_set(mf61, which):
    tire = load_default() if which == "slick" else mf61
    new = T.renormalised(tire, 1.7 * tire["FNOMIN"], 1.4 * tire["LONGVL"])
    assert new["FNOMIN"] == 1.7 * tire["FNOMIN"]
    fz = tire["FNOMIN"] * np.array([0.3, 0.8, 1.0, 1.6, 2.2])
    checks = [lambda t: t.effective_rolling_radius(fz, 60.0),
              lambda t: t.rolling_resistance_moment(fz, 500.0, 25.0)]
    if which == "slick":  # MF 6.x: Kx / Cx, and Kx is the fit's
        checks.append(lambda t: t.relaxation_lengths(fz))
    for f in checks:
        assert np.allclose(np.asarray(f(new), dtype=float), np.asarray(f(tire), dtype=float),
                           rtol=1e-12, atol=0.0)


def test_repressurised_keeps_the_forces_at_every_pressure(mf61):
    """The MF 6.1 sample (NOMPRES 260 kPa) restated at 160 kPa: forces, rolling resistance,
    relaxation lengths and rolling radius equal at 120-280 kPa; the coefficients changed."""
    new = T.repressurised(mf61, 1.6e5)
    assert new["NOMPRES"] == new["INFLPRES"] == 1.6e5 and mf61["NOMPRES"] == 2.6e5
    assert new["PPX1"] != mf61["PPX1"] and new["PDY1"] != mf61["PDY1"]
    fz = np.array([2000.0, 6000.0, 9000.0])
    kappa, alpha = np.array([0.05, -0.1, 0.2]), np.array([0.05, -0.1, 0.02])
    gamma = np.array([0.0, 0.03, -0.02])
    for p in (1.2e5, 1.6e5, 2.2e5, 2.8e5):
        a, b = mf61.with_pressure(p), new.with_pressure(p)
        fa, fb = a.forces(fz, kappa, alpha, gamma, 20.0), b.forces(fz, kappa, alpha, gamma, 20.0)
        for c in ("fx", "fy", "my"):
            assert np.allclose(getattr(fa, c), getattr(fb, c), rtol=1e-12, atol=1e-9), (p, c)
        assert np.allclose(a.relaxation_lengths(fz), b.relaxation_lengths(fz), rtol=1e-12)
        assert np.allclose(a.effective_rolling_radius(fz, 60.0),
                           b.effective_rolling_radius(fz, 60.0), rtol=1e-12)
    slick = load_default()  # MF 5.2: no pressure, unchanged
    assert T.repressurised(slick, 1.6e5).packed.tolist() == slick.packed.tolist()


def test_nompres_from_the_data_converts_the_start_file(mf61):
    data = _rig_data(mf61, [4000.0, 7000.0], pressures=(2.2e5,))
    tested = T.tested_tire(mf61, data)
    assert tested.tire["NOMPRES"] == 2.2e5
    line = [w for w in tested.warnings if w.startswith("NOMPRES 220 kPa, the start file's 260")]
    assert len(line) == 1 and line[0].endswith("not fitted (one pressure level)"), tested.warnings
    # the fit starts from the start tire's forces at the data's pressure (at the new FNOMIN)
    ren = T.renormalised(mf61, tested.tire["FNOMIN"], tested.tire["LONGVL"])
    f0 = ren.with_pressure(2.2e5).forces(data.fz, data.kappa, data.alpha, 0.0, 20.0)
    f1 = tested.tire.forces(data.fz, data.kappa, data.alpha, 0.0, 20.0)
    assert np.allclose(f0.fy, f1.fy, rtol=1e-10) and np.allclose(f0.fx, f1.fx, rtol=1e-10)
