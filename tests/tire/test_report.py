"""`wheelslip tire report`: the numbers against brute-force evaluations of the curves, the
checks, the files, and one-line errors."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from tire_cases import symmetric_tire
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.errors import ConfigError
from wheelslip.tire import default_tire_path, load, load_default
from wheelslip.tire.report import tire_report, to_markdown, write_report

runner = CliRunner()


def _run(*args):
    return runner.invoke(app, [str(a) for a in args])


def _one_line_error(res, *needles):
    assert res.exit_code == 2, res.output
    err = res.output.strip()
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err, err
    for n in needles:
        assert n in err, err


@pytest.fixture(scope="module")
def mf61(shared_tires):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load(shared_tires / "MagicFormula61_Paramerters.tir")


@pytest.mark.parametrize("which", ["default", "mf61"])
def test_numbers_equal_brute_force_on_the_curves(which, request):
    tire = load_default() if which == "default" else request.getfixturevalue("mf61")
    rep = tire_report(tire, [0.6 * tire["FNOMIN"], 1.3 * tire["FNOMIN"]], speed=25.0)
    assert rep.version == tire.version and len(rep.loads) == 2
    k = np.linspace(-1.0, 1.0, 400001)
    a = np.linspace(0.0, 0.5, 50001)
    for pt in rep.loads:
        fx = tire.forces(pt.fz, k, 0.0, 0.0, 25.0).fx
        i, j = int(np.argmax(fx)), int(np.argmin(fx))
        assert pt.fx_drive == pytest.approx(fx[i], rel=1e-9) and pt.fx_drive >= fx[i] - 1e-9
        assert pt.fx_brake == pytest.approx(fx[j], rel=1e-9) and pt.fx_brake <= fx[j] + 1e-9
        assert abs(pt.kappa_drive - k[i]) < 2e-5 and abs(pt.kappa_brake - k[j]) < 2e-5
        fy = tire.forces(pt.fz, 0.0, a, 0.0, 25.0).fy
        m = int(np.argmax(np.abs(fy)))
        assert abs(pt.fy_peak) == pytest.approx(abs(fy[m]), rel=1e-6)
        assert abs(pt.alpha_peak - a[m]) < 2e-4
        h = 1e-6  # slopes of the curves at zero slip
        t0 = tire.with_coefficients(PHX1=0.0, PHX2=0.0, PVX1=0.0, PVX2=0.0, PHY1=0.0, PHY2=0.0,
                                    PVY1=0.0, PVY2=0.0)
        kx = (t0.fx_pure(pt.fz, h) - t0.fx_pure(pt.fz, -h)) / (2 * h)
        ky = (t0.fy_pure(pt.fz, h) - t0.fy_pure(pt.fz, -h)) / (2 * h)
        assert pt.kx == pytest.approx(float(kx), rel=1e-6)
        assert pt.ky == pytest.approx(float(ky), rel=1e-6)
    assert rep.warnings == []


def test_peak_friction_is_the_peak_of_a_shift_free_curve():
    t = symmetric_tire()
    rep = tire_report(t, [4000.0])
    pt = rep.loads[0]
    assert pt.fx_drive == pytest.approx(pt.mux * 4000.0, rel=1e-9)
    assert pt.fx_brake == pytest.approx(-pt.mux * 4000.0, rel=1e-9)
    assert pt.kappa_brake == pytest.approx(-pt.kappa_drive, rel=1e-6)  # symmetric tire


def test_checks_flag_wrong_signs_and_ranges(mf61):
    wrong = load_default().with_coefficients(PKY1=25.0)  # positive cornering stiffness
    rep = tire_report(wrong, [3000.0])
    assert any("Ky" in w and "not negative" in w for w in rep.warnings)
    rep = tire_report(mf61, [20000.0])  # FZMAX = 18000 N in the file
    assert any("outside the file's load range" in w for w in rep.warnings)
    rep = tire_report(mf61.with_pressure(4.5e5), [6000.0])
    assert any("INFLPRES" in w and "PRESMAX" in w for w in rep.warnings)
    assert "INFLPRES" in to_markdown(rep) and "## Checks" in to_markdown(rep)


@pytest.mark.parametrize("loads", [[], [0.0], [-1.0], [float("nan")]])
def test_bad_loads_are_refused(loads):
    with pytest.raises(ConfigError, match="loads: expected positive finite loads"):
        tire_report(load_default(), loads)
    with pytest.raises(ConfigError, match="speed"):
        tire_report(load_default(), None, speed=0.0)


def test_pressure_changes_the_mf61_numbers(mf61):
    lo = tire_report(mf61.with_pressure(2.2e5), [6000.0]).loads[0]
    hi = tire_report(mf61.with_pressure(3.0e5), [6000.0]).loads[0]
    assert lo.kx != hi.kx and lo.mux != hi.mux and lo.sigma_kappa != hi.sigma_kappa


def test_write_report_files(tmp_path, mf61):
    rep = tire_report(mf61)
    paths = write_report(mf61, rep, tmp_path / "r")
    names = {p.name for p in paths}
    assert names == {"report.md", "report.json", "fx_kappa.png", "fy_alpha.png", "combined.png"}
    data = json.loads((tmp_path / "r" / "report.json").read_text())
    assert data["version"] == "6.1" and data["pressure"] == mf61["INFLPRES"]
    assert [p["fz"] for p in data["loads"]] == pytest.approx([3376.0, 6752.0, 10128.0])
    md = (tmp_path / "r" / "report.md").read_text()
    assert "MF 6.1" in md and "2.6 bar" in md
    for name in ("fx_kappa.png", "fy_alpha.png", "combined.png"):
        assert (tmp_path / "r" / name).read_bytes()[:4] == b"\x89PNG"


def test_cli_report_json_and_files(tmp_path):
    out = tmp_path / "rep"
    res = _run("tire", "report", default_tire_path(), "--out", out, "--loads", "2000,4000",
               "--json", "--no-plots")
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["version"] == "5.2" and [p["fz"] for p in data["loads"]] == [2000.0, 4000.0]
    assert (out / "report.md").exists() and not (out / "fx_kappa.png").exists()
    # the default slick's documented numbers (docs/tire.md): mux 1.0 at FNOMIN = 4000 N
    assert data["loads"][1]["mux"] == pytest.approx(1.0, abs=1e-12)


def test_cli_report_mf61_with_pressure(tmp_path, shared_tires):
    res = _run("tire", "report", shared_tires / "MagicFormula61_Paramerters.tir", "--out",
               tmp_path, "--pressure", "240000", "--no-plots")
    assert res.exit_code == 0, res.output
    assert "2.4 bar" in res.output and "checks passed" in res.output


def test_cli_report_errors_are_one_line(tmp_path):
    _one_line_error(_run("tire", "report", tmp_path / "none.tir"), "FILE: expected a .tir file")
    bad = tmp_path / "bad.tir"
    bad.write_text("[MODEL]\nFITTYP = 6\n[VERTICAL]\nFNOMIN = abc\n")
    _one_line_error(_run("tire", "report", bad, "--out", tmp_path), "FNOMIN")
    _one_line_error(_run("tire", "report", default_tire_path(), "--loads", "2000,heavy"),
                    "--loads")
    _one_line_error(_run("tire", "report", default_tire_path(), "--loads", "-5"), "loads")
    _one_line_error(_run("tire", "report", default_tire_path(), "--pressure", "2e5"),
                    "MF 5.2", "no inflation pressure")


def test_cli_report_of_the_default_tire(tmp_path):
    """`wheelslip tire report default` (the README's command) reports the packaged slick: its
    driving optimum at the nominal load is the 4.40 % (mu 0.6) scaled to the file's mu 1."""
    r = _run("tire", "report", "default", "--out", tmp_path / "rep", "--json", "--no-plots")
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    nominal = min(data["loads"], key=lambda p: abs(p["fz"] - data["fnomin"]))
    # the optimum slip scales with mu here: 4.40 % driving (4.60 % ISO) at mu 0.6 (docs/tire.md)
    assert nominal["kappa_drive"] == pytest.approx(0.044 / (1 - 0.044) / 0.6, abs=5e-4)
    assert (tmp_path / "rep" / "report.md").is_file()
