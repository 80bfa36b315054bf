"""The rig filter of `wheelslip tire fit`: a run with a warm-up and transitions between sweeps
fits as its clean grid does once filtered, and worse without; the rules and counts reported;
options; the rules on points without a time channel."""

from __future__ import annotations

import dataclasses
import json
import warnings

import numpy as np
import pytest
from rig_runs import RATE, T_WARM, WARM_S, rig_run
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.errors import MeasurementError
from wheelslip.tire import load, load_default
from wheelslip.tire import tested as T
from wheelslip.tire.fit import fit_tire
from wheelslip.tire.measured import read_measurements, write_measurements
from wheelslip.tire.optimal import optimal_slip
from wheelslip.tire.rigfilter import FilterRules, _window_rate, filter_samples, parse_rules

runner = CliRunner()
STAGES = ("fx0", "fx", "fxall")  # the optimal slip's stages (the lateral ones take longest)


@pytest.fixture(scope="module")
def mf61(shared_tires):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load(shared_tires / "MagicFormula61_Paramerters.tir")


@pytest.fixture(scope="module")
def run(mf61):
    return rig_run(mf61, seed=2)


def test_window_rate_sees_ramps_not_noise_or_sparse_points():
    t = np.arange(30) / 10.0
    step = _window_rate(t, np.where(np.arange(30) > 14, 1.0, 0.0), 0.5)
    assert np.flatnonzero(step > 0.0).tolist() == [13, 14, 15, 16]  # +-0.25 s of the step
    assert _window_rate(t, 3.0 * t, 0.5)[5] == pytest.approx(3.0)
    rng = np.random.default_rng(0)
    noise = _window_rate(np.arange(1000) / 100.0, 20.0 * rng.standard_normal(1000), 0.5)
    assert np.percentile(noise, 99) < 4.0 * 20.0  # N/s of 20 N noise at 100 Hz
    assert not np.any(_window_rate(np.arange(10.0), 100.0 * np.arange(10.0), 0.5))  # 1 s apart


def test_filter_drops_the_warmup_and_transitions(run):
    kept, rep = filter_samples(run.data)
    drop = np.ones(len(run.data), dtype=bool)
    # which samples were kept: match them back by time
    drop[np.searchsorted(run.data.t, kept.t)] = False
    assert np.all(drop[run.kind == 2])  # every transition sample
    warm = run.kind == 1
    # the warm-up until the tread is within 5 degC of the run's median (60 degC): the first
    # 10.3 s of 12, where the friction was below 0.96 of the warm tire's
    cold = warm & (run.data.temp < T_WARM - 5.0)
    assert np.all(drop[cold])
    # the warm rest is kept but for the last 0.2 s: the jump to the first sweep's kappa -0.3
    late = warm & ~cold & (run.data.t > WARM_S - 0.25)
    assert np.all(drop[late]) and not np.any(drop[warm & ~cold & ~late])
    # of the grid, only the sweep ends within 0.25 s of a transition (95 of 2408)
    grid_dropped = int(np.sum(drop[run.kind == 0]))
    assert 0 < grid_dropped < 0.05 * np.sum(run.kind == 0)
    assert rep.dropped == int(drop.sum()) == len(run.data) - len(kept)
    assert rep.warmup == int(cold.sum()) == 103
    assert rep.transition + rep.off_level == int(np.sum(drop & ~cold))
    line = rep.line()
    assert line.startswith(f"rig filter dropped {rep.dropped} of {len(run.data)} samples: "
                           f"{rep.warmup} warm-up (until the tread temperature is within 5 degC")
    assert f"{rep.transition} transitions (load faster than " in line
    assert "slip angle faster than 10 deg/s or slip faster than 0.5/s over 0.5 s" in line


def _fit_error(truth, data):
    """Optimal slip error (pp) at 0.5-2 FNOMIN, mu 1, and the fitted FNOMIN."""
    tested = T.tested_tire(load_default(), data)
    res = fit_tire(tested.tire, tested.data, stages=STAGES)
    loads = truth["FNOMIN"] * np.array([0.5, 0.75, 1.0, 1.25, 1.5, 2.0])
    err = optimal_slip(res.tire, loads).kappa_iso - optimal_slip(truth, loads).kappa_iso
    return 100.0 * err, res


def test_filtered_run_fits_as_the_clean_grid(mf61, run):
    """Measured (seed 2): the clean grid's optimal-slip error 0.01 to -0.16 pp; the filtered
    run's within 0.01 pp of it; the run as it comes 0.2-1.1 pp off (0.5-0.9 pp before the
    longitudinal stages weighted each load level by its noise) and FNOMIN 4726 N (the
    transitions' loads counted as levels) instead of the tested 6752 N."""
    clean, r_clean = _fit_error(mf61, run.clean)
    filtered, r_filt = _fit_error(mf61, filter_samples(run.data)[0])
    raw, r_raw = _fit_error(mf61, run.data)
    assert r_filt.tire["FNOMIN"] == r_clean.tire["FNOMIN"] == 6752.0
    assert np.max(np.abs(filtered - clean)) < 0.03, (filtered, clean)
    assert np.max(np.abs(clean)) < 0.2 and np.max(np.abs(filtered)) < 0.2
    assert np.max(np.abs(raw)) > 0.5 and r_raw.tire["FNOMIN"] != 6752.0, raw
    exact = mf61.forces(run.clean.fz, run.clean.kappa, run.clean.alpha, 0.0, 20.0).fx
    rms = {k: float(np.sqrt(np.mean((r.tire.forces(run.clean.fz, run.clean.kappa,
                                                   run.clean.alpha, 0.0, 20.0).fx - exact) ** 2)))
           for k, r in (("clean", r_clean), ("filtered", r_filt), ("raw", r_raw))}
    assert rms["filtered"] < 1.1 * rms["clean"] and rms["raw"] > 2.0 * rms["clean"], rms


def test_cli_reports_the_filter_and_its_options(mf61, run, tmp_path):
    csv = tmp_path / "run.csv"
    write_measurements(run.data, csv)
    back = read_measurements(csv)
    assert np.array_equal(back.t, run.data.t) and np.array_equal(back.temp, run.data.temp)
    out = tmp_path / "f.tir"
    base = ["tire", "fit", str(csv), "--out", str(out), "--stages", ",".join(STAGES),
            "--no-plots"]
    r = runner.invoke(app, base)
    assert r.exit_code == 0, r.output
    kept, rep = filter_samples(back)
    assert f"note: {rep.line()}" in r.stderr.splitlines()
    assert f"fit of {len(kept)} points (4 loads" in r.stdout
    payload = json.loads((tmp_path / "f_report" / "fit_report.json").read_text())
    assert payload["filter"]["warmup"] == rep.warmup and payload["filter"]["dropped"] == (
        rep.dropped)
    assert rep.line() in (tmp_path / "f_report" / "fit_report.md").read_text()
    # warm-up by time instead of the tread temperature: the first 12 s
    r = runner.invoke(app, [*base, "--filter-rules", f"warmup={WARM_S},temp=0"])
    assert r.exit_code == 0, r.output
    assert f"{int(WARM_S * RATE)} warm-up (first 12 s of each run)" in r.stderr
    # off: every sample fitted
    r = runner.invoke(app, [*base, "--no-filter"])
    assert r.exit_code == 0 and f"fit of {len(run.data)} points" in r.stdout, r.output
    assert "note: rig filter off (--no-filter)" in r.stderr


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--filter-rules", "warmup=-1"], "--filter-rules: warmup: expected a number >= 0 (s)"),
        (["--filter-rules", "slope=3"], "--filter-rules: expected key=value with key one of"),
        (["--filter-rules", "temp"], "got 'temp'"),
        (["--no-filter", "--filter-rules", "temp=3"], "--filter-rules: contradicts --no-filter"),
    ],
)
def test_bad_filter_options_are_one_line(run, tmp_path, args, needle):
    write_measurements(run.clean, tmp_path / "d.csv")
    out = tmp_path / "o.tir"
    r = runner.invoke(app, ["tire", "fit", str(tmp_path / "d.csv"), "--out", str(out), *args])
    assert r.exit_code == 2, r.output
    assert r.stderr.startswith("error: ") and needle in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()


def test_points_without_time_keep_every_grid_point(mf61, run):
    kept, rep = filter_samples(run.clean)
    assert len(kept) == len(run.clean) and rep.dropped == 0
    assert rep.rules["transition"] == "no time channel t"
    # without time the load ramps between the levels are still off-level; the levels' loads,
    # measured with 1 % noise, are not (the ramps within a level need the time channel)
    m = run.data.subset(run.kind != 1)
    kind = run.kind[run.kind != 1]
    rng = np.random.default_rng(0)
    m = dataclasses.replace(m, t=None, temp=None,
                            fz=m.fz * (1.0 + 0.01 * rng.standard_normal(len(m))))
    levels = mf61["FNOMIN"] * np.array([0.5, 1.0, 1.5, 2.0])
    between = np.min(np.abs(run.data.fz[run.kind != 1, None] - levels), axis=1) > 0.0
    assert np.all(kind[between] == 2) and between.sum() == 12  # 4 samples x 3 load steps
    kept, rep = filter_samples(m)
    dropped = ~np.isin(m.fz, kept.fz)
    assert rep.warmup == rep.transition == 0 and rep.off_level == int(dropped.sum())
    # every ramp sample over 8 % from each level (the noisy levels' +-3 sigma, +5 %, hide
    # the others), and no level's point
    far = np.min(np.abs(m.fz[:, None] / levels - 1.0), axis=1) > 0.08
    assert np.all(dropped[between & far]) and not np.any(dropped[~between])
    assert (between & far).sum() >= 6


def test_time_going_back_is_refused(run, tmp_path):
    m = run.clean.subset(np.arange(len(run.clean)) < 20)
    m = dataclasses.replace(m, t=np.r_[np.arange(10.0), np.arange(10.0)])
    write_measurements(m, tmp_path / "d.csv")
    with pytest.raises(MeasurementError, match=r"d.csv:12: column 't': time 0 s after 9 s, "
                                               "expected the rows in time order"):
        read_measurements(tmp_path / "d.csv")


def test_parse_rules():
    assert parse_rules(None) == FilterRules()
    r = parse_rules("warmup=5, alpha-rate=8,level-share=0")
    assert (r.warmup, r.alpha_rate, r.level_share, r.temp) == (5.0, 8.0, 0.0, 5.0)
