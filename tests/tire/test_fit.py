"""`wheelslip tire fit`: recovery of known tires from synthetic measurements, what is fitted,
measured-data errors, the command."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.errors import MeasurementError
from wheelslip.tire import default_tire_path, load, load_default, save
from wheelslip.tire.fit import fit_tire
from wheelslip.tire.measured import Measurements, read_measurements, write_measurements

runner = CliRunner()
PERTURB = ("PCX1", "PDX1", "PKX1", "PEX1", "PCY1", "PDY1", "PKY1", "PEY1", "RBX1", "RBY1")


@pytest.fixture(scope="module")
def mf61(shared_tires):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load(shared_tires / "MagicFormula61_Paramerters.tir")


def _rig_data(truth, loads, noise=0.0, seed=0, pressures=(None,), gammas=(0.0,)):
    """A test rig's sweeps: kappa sweeps at alpha 0, alpha sweeps at kappa 0, and kappa sweeps
    at two slip angles, per load (and pressure, camber); forces from ``truth`` plus noise."""
    k = np.linspace(-0.3, 0.3, 41)
    a = np.linspace(-0.25, 0.25, 41)
    rows = []
    for pr in pressures:
        for g in gammas:
            for fz in loads:
                rows += [(fz, kk, 0.0, g, pr) for kk in k]
                rows += [(fz, 0.0, aa, g, pr) for aa in a]
                rows += [(fz, kk, aa, g, pr) for aa in (0.03, 0.08) for kk in k[::2]]
    fz, kap, alp, gam, pres = (np.array(c, dtype=float) for c in zip(*rows, strict=True))
    fx, fy = np.empty(len(fz)), np.empty(len(fz))
    for pr in pressures:
        sel = np.isnan(pres) if pr is None else pres == pr
        t = truth if pr is None else truth.with_pressure(pr)
        f = t.forces(fz[sel], kap[sel], alp[sel], gam[sel], 20.0)
        fx[sel], fy[sel] = f.fx, f.fy
    rng = np.random.default_rng(seed)
    n = len(fz)
    fx = fx + noise * fz * rng.standard_normal(n)
    fy = fy + noise * fz * rng.standard_normal(n)
    return Measurements(fz, kap, alp, gam, np.full(n, 20.0), pres, fx, fy, "rig")


def _start(truth, factor=0.8):
    return truth.with_coefficients(**{k: truth[k] * factor for k in PERTURB})


def test_noise_free_mf52_recovers_the_tire():
    truth = load_default()
    data = _rig_data(truth, [2000.0, 4000.0, 6000.0])
    res = fit_tire(_start(truth, 0.85), data)
    assert res.rms_fx_before > 100.0 and res.rms_fy_before > 100.0
    assert res.rms_fx_after < 0.05 and res.rms_fy_after < 0.05  # N, from hundreds
    for k in ("PCX1", "PDX1", "PKX1", "PCY1", "PDY1", "PKY1"):
        assert res.tire[k] == pytest.approx(truth[k], rel=1e-4), k
    assert res.tire.version == "5.2"
    assert [s.name for s in res.stages] == ["fx0", "fy0", "fx", "fy", "fxall"]


def test_noisy_mf61_fits_to_the_noise_level(mf61):
    data = _rig_data(mf61, [3000.0, 5000.0, 7000.0, 9000.0], noise=0.005, seed=1)
    exact = mf61.forces(data.fz, data.kappa, data.alpha, data.gamma, data.vx)
    res = fit_tire(_start(mf61), data)
    for f in ("fx", "fy"):
        noise_rms = float(np.sqrt(np.mean((getattr(exact, f) - getattr(data, f)) ** 2)))
        after = getattr(res, f"rms_{f}_after")
        # least squares reaches the true tire's residual (the noise), and beats it only by
        # fitting the noise with its ~15 coefficients per stage (a few per cent)
        assert 0.9 * noise_rms < after <= 1.001 * noise_rms, (f, after, noise_rms)
        assert getattr(res, f"rms_{f}_before") > 5 * noise_rms
    for k in ("PDX1", "PKX1", "PDY1"):
        assert res.tire[k] == pytest.approx(mf61[k], rel=0.02), k
    # PKY1, PKY2, PKY4 trade off against each other in MF 6.1's Ky(Fz); the cornering
    # stiffness itself is what the data determine
    fz = np.array([3000.0, 5000.0, 7000.0, 9000.0])
    assert np.allclose(res.tire.cornering_stiffness(fz), mf61.cornering_stiffness(fz), rtol=0.02)
    assert np.allclose(res.tire.slip_stiffness(fz), mf61.slip_stiffness(fz), rtol=0.02)
    assert res.tire.version == "6.1" and res.seconds < 60.0


def test_far_start_reaches_the_noise_level(mf61):
    # the packaged MF 5.2 slick (FNOMIN 4000 N, no kappa-induced side force: RVY = 0) as the
    # start for the MF 6.1 sample's data (FNOMIN 6752 N): at nominal pressure and zero camber
    # MF 6.1's Fx is an MF 5.2 curve, so the MF 5.2 fit can reach the noise; it needs the two
    # starts per stage and the seeding of the zero combined-slip coefficients
    f0 = mf61["FNOMIN"]
    data = _rig_data(mf61, [0.45 * f0, 0.75 * f0, 1.05 * f0, 1.35 * f0], noise=0.005, seed=1)
    exact = mf61.forces(data.fz, data.kappa, data.alpha, data.gamma, data.vx)
    start = load_default()
    assert start["RVY5"] == 0.0 and start.version == "5.2"
    res = fit_tire(start, data)
    for f in ("fx", "fy"):
        noise_rms = float(np.sqrt(np.mean((getattr(exact, f) - getattr(data, f)) ** 2)))
        assert getattr(res, f"rms_{f}_after") < 1.02 * noise_rms, f
        assert getattr(res, f"rms_{f}_before") > 10 * noise_rms
    assert res.tire.version == "5.2" and res.tire["FNOMIN"] == 4000.0


def test_reported_rms_equals_the_written_file(mf61, tmp_path):
    data = _rig_data(mf61, [4000.0, 8000.0], noise=0.003)
    res = fit_tire(_start(mf61, 0.9), data)
    save(res.tire, tmp_path / "f.tir")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        back = load(tmp_path / "f.tir")
    f = back.forces(data.fz, data.kappa, data.alpha, data.gamma, data.vx)
    assert float(np.sqrt(np.mean((f.fx - data.fx) ** 2))) == pytest.approx(res.rms_fx_after)
    assert float(np.sqrt(np.mean((f.fy - data.fy) ** 2))) == pytest.approx(res.rms_fy_after)


def test_only_identifiable_coefficients_are_fitted(mf61):
    one_load = fit_tire(_start(mf61), _rig_data(mf61, [6000.0]))
    fitted = {c for s in one_load.stages for c in s.coefficients}
    assert "PDX1" in fitted and "PKY1" in fitted
    assert not fitted & {"PDX2", "PKX2", "PEX3", "PDY2", "PKY2", "PDX3", "PPX1", "PPY1", "RBX3"}
    two = fit_tire(_start(mf61), _rig_data(mf61, [4000.0, 8000.0]))
    fitted2 = {c for s in two.stages for c in s.coefficients}
    assert {"PDX2", "PKX2", "PDY2"} <= fitted2 and "PEX3" not in fitted2
    # the coefficients not fitted keep the start tire's values
    assert one_load.tire["PDX2"] == mf61["PDX2"] and one_load.tire["QSY1"] == mf61["QSY1"]


def test_pressure_terms_are_fitted_from_two_or_three_pressures(mf61):
    start = _start(mf61, 0.9).with_coefficients(PPX1=0.0, PPX3=0.0, PPY1=0.0, PPY3=0.0)
    two = fit_tire(start, _rig_data(mf61, [4000.0, 7000.0], pressures=(2.2e5, 3.0e5)))
    fitted = {c for s in two.stages for c in s.coefficients}
    assert {"PPX1", "PPX3", "PPY1", "PPY3"} <= fitted and not fitted & {"PPX2", "PPX4", "PPY4"}
    assert two.rms_fx_after < 1.0 and two.rms_fy_after < 1.0
    assert two.tire["PPX1"] == pytest.approx(mf61["PPX1"], rel=1e-3)
    assert two.tire["PPX3"] == pytest.approx(mf61["PPX3"], rel=1e-3)
    three = fit_tire(start, _rig_data(mf61, [4000.0, 7000.0], pressures=(2.2e5, 2.6e5, 3.0e5)))
    assert {"PPX2", "PPX4", "PPY4"} <= {c for s in three.stages for c in s.coefficients}
    assert three.rms_fx_after < 1.0 and three.rms_fy_after < 1.0


def test_stages_and_missing_forces(mf61):
    data = _rig_data(mf61, [5000.0])
    only_fx = Measurements(data.fz, data.kappa, data.alpha, data.gamma, data.vx, data.pressure,
                           data.fx, None, "fx only")
    res = fit_tire(_start(mf61), only_fx)
    assert [s.name for s in res.stages] == ["fx0", "fx", "fxall"] and res.rms_fy_after is None
    assert any(s.startswith("fy0") for s in res.skipped)
    with pytest.raises(MeasurementError, match="unknown stage 'mz'"):
        fit_tire(mf61, data, stages=("mz",))
    with pytest.raises(MeasurementError, match="pressure.*MF 5.2"):
        fit_tire(load_default(), _rig_data(mf61, [5000.0], pressures=(2.4e5,)))
    with_alpha = data.subset(data.alpha != 0.0)  # no alpha = 0 points: no pure Fx curve
    with pytest.raises(MeasurementError, match="nothing to fit"):
        fit_tire(mf61, with_alpha, stages=("fx0",))


# ---- measured-data files ----------------------------------------------------------------
def test_csv_round_trip(tmp_path, mf61):
    data = _rig_data(mf61, [5000.0], pressures=(2.4e5,))
    write_measurements(data, tmp_path / "d.csv")
    back = read_measurements(tmp_path / "d.csv")
    for k in ("fz", "kappa", "alpha", "gamma", "vx", "pressure", "fx", "fy"):
        assert np.array_equal(getattr(back, k), getattr(data, k)), k


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("", "empty file"),
        ("fz,kappa,fx\n1,2,3\n", ":1: missing column 'alpha'"),
        ("fz,kappa,alpha\n1,2,3\n", "no force column"),
        ("fz,kappa,alpha,fx,slip\n1,0,0,1,2\n", ":1: unknown column 'slip'"),
        ("fz,kappa,alpha,fx,fx\n1,0,0,1,2\n", "column 'fx' appears twice"),
        ("fz,kappa,alpha,fx\n", "no data rows"),
        ("fz,kappa,alpha,fx\n4000,0,0,10\n4000,0.1,0,nan\n", ":3: column 'fx': expected a finite"),
        ("fz,kappa,alpha,fx\n4000,0,0,10\n4000,,0,5\n", ":3: column 'kappa': expected a number"),
        ("fz,kappa,alpha,fx\n4000,0,0,ten\n", ":2: column 'fx': expected a number, got 'ten'"),
        ("fz,kappa,alpha,fx\n4000,0,0\n", ":2: expected 4 values"),
        ("fz,kappa,alpha,fx\n-10,0,0,5\n", ":2: column 'fz': expected a load > 0 N"),
    ],
)
def test_bad_csv_is_one_clear_error(tmp_path, text, needle):
    f = tmp_path / "m.csv"
    f.write_text(text)
    with pytest.raises(MeasurementError) as e:
        read_measurements(f)
    assert needle in str(e.value) and "\n" not in str(e.value)
    assert str(e.value).startswith(str(f))


# ---- the command ------------------------------------------------------------------------
def test_cli_fit_writes_a_better_tire(tmp_path):
    truth = load_default()
    write_measurements(_rig_data(truth, [2500.0, 5000.0], noise=0.002), tmp_path / "m.csv")
    start = tmp_path / "start.tir"
    save(_start(truth, 0.85), start)
    out = tmp_path / "fit" / "fitted.tir"
    res = runner.invoke(app, ["tire", "fit", str(tmp_path / "m.csv"), "--start", str(start),
                              "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.output)
    assert summary["rms_fx_after"] < 0.1 * summary["rms_fx_before"]
    assert summary["rms_fy_after"] < 0.1 * summary["rms_fy_before"]
    assert summary["points"] == 2 * (41 + 41 + 42)
    fitted = load(out)
    # FNOMIN is the data's (the lower of the two loads), so PKX1 means another thing than the
    # truth's; the slip stiffness it gives is the truth's
    assert fitted["FNOMIN"] == 2500.0 and truth["FNOMIN"] == 4000.0
    fz = np.array([2500.0, 5000.0])
    assert np.allclose(fitted.slip_stiffness(fz), truth.slip_stiffness(fz), rtol=0.01)
    text = runner.invoke(app, ["tire", "fit", str(tmp_path / "m.csv"), "--start", str(start),
                               "--out", str(out)])
    assert text.exit_code == 0, text.output
    assert "MF 5.2 fit of 248 points (2 loads, 1 cambers)" in text.output
    assert (tmp_path / "fit" / "fitted_report" / "fit_report.md").is_file()


def test_cli_fit_errors_are_one_line(tmp_path):
    f = tmp_path / "m.csv"
    f.write_text("fz,kappa,alpha,fx\n4000,0,0,10\n4000,0.1,0,NaN\n")
    good = tmp_path / "good.csv"
    good.write_text("fz,kappa,alpha,fx\n4000,0,0,10\n4000,0.1,0,3000\n")
    for args, needle in (
        ([str(f)], "m.csv:3: column 'fx': expected a finite number"),
        ([str(tmp_path / "none.csv")], "DATA: expected a CSV file of measurements, but "),
        ([str(good), "--start", str(tmp_path / "none.tir")], "--start: expected a .tir file, but "),
        ([str(good), "--stages", "fx0,mz"], "unknown stage 'mz'"),
        ([default_tire_path()], "unknown column"),
    ):
        res = runner.invoke(app, ["tire", "fit", *args, "--out", str(tmp_path / "o.tir")])
        assert res.exit_code == 2, res.output
        err = res.output.strip()
        assert err.startswith("error: ") and "\n" not in err and needle in err, err


def test_the_batched_jacobian_fits_bit_for_bit_as_scipys_own_loop(mf61, monkeypatch):
    # the finite-difference steps in one kernel call (least_squares' workers) against scipy
    # evaluating them one by one: the same tire, the same evaluations, to the bit; with two
    # pressures (a kernel call per pressure) and noise
    import wheelslip.tire.fit as fit

    data = _rig_data(mf61, [3000.0, 6000.0, 9000.0], noise=0.004, seed=3,
                     pressures=(2.0e5, 2.6e5))
    batched = fit_tire(_start(mf61), data)
    monkeypatch.setattr(fit, "BATCH_JACOBIAN", False)
    plain = fit_tire(_start(mf61), data)
    assert np.array_equal(batched.tire.packed, plain.tire.packed)
    assert [s.nfev for s in batched.stages] == [s.nfev for s in plain.stages]
    assert batched.rms_fx_after < 0.5 * batched.rms_fx_before  # a fit that moved
