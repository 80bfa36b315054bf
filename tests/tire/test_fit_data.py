"""Measured data in other layouts: `--columns` maps (names, units, SAE signs), the TTC preset,
values whose size betrays a wrong unit."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from wheelslip.errors import MeasurementError
from wheelslip.tire import load
from wheelslip.tire.columns import PRESETS, load_column_map
from wheelslip.tire.measured import read_measurements

TTC_NAMES = "ET V N SA IA RL RE P FX FY FZ MX MZ NFX NFY RST TSTI TSTC TSTO AMBTMP SR".split()
TTC_UNITS = "s kph rpm deg deg cm cm kPa N N N N-m N-m none none degC degC degC degC degC none"


@pytest.fixture(scope="module")
def mf61(shared_tires):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load(shared_tires / "MagicFormula61_Paramerters.tir")


def _iso_points(alpha_long=-3.0):
    """ISO-W SI points: a lateral sweep and a longitudinal one (at ``alpha_long`` deg) at two
    loads and a camber."""
    a = np.radians(np.linspace(-12.0, 12.0, 25))
    k = np.linspace(-0.2, 0.2, 21)
    fz = np.r_[np.full(a.size, 1100.0), np.full(k.size, 1540.0)]
    alpha = np.r_[a, np.full(k.size, math.radians(alpha_long))]
    kappa = np.r_[np.zeros(a.size), k]
    gamma = np.full(fz.size, math.radians(2.0))
    return fz, kappa, alpha, gamma


def _write_ttc(path, tire, units=TTC_UNITS, names=TTC_NAMES, sae=True, alpha_long=-3.0):
    """A TTC-style run file (description, names, units, tab-separated rows; SAE axes)."""
    fz, kappa, alpha, gamma = _iso_points(alpha_long)
    vx = 40.0 / 3.6
    f = tire.forces(fz, kappa, alpha, gamma, vx)
    s = -1.0 if sae else 1.0
    rows = []
    for i in range(fz.size):
        d = dict(ET=1.0 * i, V=40.0, N=400.0, SA=s * math.degrees(alpha[i]),
                 IA=math.degrees(gamma[i]), RL=20.0, RE=20.5, P=83.0, FX=f.fx[i], FY=s * f.fy[i],
                 FZ=s * fz[i], MX=1.0, MZ=s * 5.0, NFX=0.0, NFY=0.0, RST=30.0, TSTI=50.0,
                 TSTC=50.0, TSTO=50.0, AMBTMP=25.0, SR=kappa[i])
        rows.append("\t".join(f"{d.get(n, 1.0):.9g}" for n in names))
    text = "Run Input file(s): synthetic\n" + "\t".join(names) + "\n"
    text += "\t".join(units.split()) + "\n" + "\n".join(rows) + "\n"
    path.write_text(text)
    return fz, kappa, alpha, gamma, f


def test_ttc_preset_reads_a_run_file_into_iso_si(tmp_path, mf61):
    fz, kappa, alpha, gamma, f = _write_ttc(tmp_path / "run1.dat", mf61)
    m = read_measurements(tmp_path / "run1.dat", load_column_map("ttc"))
    assert np.allclose(m.fz, fz) and np.allclose(m.alpha, alpha) and np.allclose(m.kappa, kappa)
    assert np.allclose(m.gamma, gamma) and np.allclose(m.fx, f.fx) and np.allclose(m.fy, f.fy)
    assert np.allclose(m.vx, 40.0 / 3.6) and np.allclose(m.pressure, 83e3)
    assert np.allclose(m.mz, 5.0)  # SAE Mz -5 -> ISO-W +5
    # the conversion keeps the physics: the MF 6.1 sample's Fy has its ISO sign after it
    assert np.all(np.sign(m.fy[:12]) == np.sign(mf61.forces(fz[:12], 0.0, alpha[:12]).fy))


def test_a_map_file_overrides_the_preset(tmp_path, mf61):
    _write_ttc(tmp_path / "run.dat", mf61, sae=False)  # ISO signs in a TTC layout
    cmap = tmp_path / "map.toml"
    cmap.write_text('preset = "ttc"\nconvention = "ISO-W"\n')
    m = read_measurements(tmp_path / "run.dat", load_column_map(cmap))
    assert np.all(m.fz > 0.0)
    # an explicit sign overrides the convention for that channel only
    cmap.write_text('preset = "ttc"\n[columns]\nfz = { name = "FZ", sign = 1 }\n')
    m2 = read_measurements(tmp_path / "run.dat", load_column_map(cmap))
    assert np.allclose(m2.fz, m.fz) and np.allclose(m2.alpha, -m.alpha)
    assert np.allclose(m2.fy, -m.fy) and np.allclose(m2.fx, m.fx)


def test_plain_map_with_units_and_signs(tmp_path):
    f = tmp_path / "rig.csv"
    f.write_text("load_lbf,slip_pct,sa_deg,fx_kn,fy_kn\n-899.2,5,-2,-1.0,0.5\n-899.2,0,0,0,0\n")
    cmap = tmp_path / "m.toml"
    cmap.write_text(
        'convention = "SAE"\n[columns]\nfz = { name = "load_lbf", unit = "lbf" }\n'
        'kappa = { name = "slip_pct", unit = "%" }\nalpha = { name = "sa_deg", unit = "deg" }\n'
        'fx = { name = "fx_kn", unit = "kN" }\nfy = { name = "fy_kn", unit = "kN" }\n'
    )
    m = read_measurements(f, load_column_map(cmap))
    assert m.fz[0] == pytest.approx(899.2 * 4.4482216152605)
    assert m.kappa[0] == pytest.approx(0.05) and m.alpha[0] == pytest.approx(math.radians(2.0))
    assert m.fx[0] == pytest.approx(-1000.0) and m.fy[0] == pytest.approx(-500.0)
    assert np.all(m.gamma == 0.0) and np.all(m.vx == 20.0) and m.mz is None


@pytest.mark.parametrize(
    ("units", "names", "mapping", "needle"),
    [
        (TTC_UNITS + " N", [*TTC_NAMES, "XTRA"], None, "column 'XTRA' is not in the map"),
        (TTC_UNITS.replace("kph", "m/s"), TTC_NAMES,
         '[columns]\nvx = { name = "V", unit = "km/h" }',
         "column 'V' (vx): the units line says 'm/s', the map"),
        (TTC_UNITS.replace("kPa", "furlong"), TTC_NAMES, None,
         "column 'P' (pressure): unknown unit 'furlong'"),
        (TTC_UNITS.replace("N N N", "N N deg"), TTC_NAMES, None,
         "column 'FZ' (fz): unit 'deg' is a angle unit, expected a force unit"),
        (TTC_UNITS, [n for n in TTC_NAMES if n != "FZ"] + ["FZZ"], None, "column 'FZZ'"),
    ],
)
def test_data_the_map_cannot_explain_is_refused(tmp_path, mf61, units, names, mapping, needle):
    _write_ttc(tmp_path / "r.dat", mf61, units=units, names=names)
    cmap = tmp_path / "m.toml"
    cmap.write_text('preset = "ttc"\n' + (mapping or ""))
    with pytest.raises(MeasurementError) as e:
        read_measurements(tmp_path / "r.dat", load_column_map(cmap))
    assert needle in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_a_mapped_channel_missing_from_the_file(tmp_path, mf61):
    names = [n for n in TTC_NAMES if n != "SA"]
    _write_ttc(tmp_path / "r.dat", mf61, names=names, units=" ".join(
        u for n, u in zip(TTC_NAMES, TTC_UNITS.split(), strict=True) if n != "SA"))
    with pytest.raises(MeasurementError, match="missing column 'SA' \\(mapped to alpha"):
        read_measurements(tmp_path / "r.dat", load_column_map("ttc"))


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("preset = 'cooper'\n", "preset: expected one of ttc"),
        ("[columns]\nslip = 'S'\n", "columns.slip: unknown quantity"),
        ("[columns]\nfz = { name = 'F', unit = 'stone' }\n", "columns.fz.unit: unknown unit"),
        ("[columns]\nfz = { name = 'F', sign = 2 }\n", "columns.fz.sign: expected 1 or -1"),
        ("convention = 'NED'\n[columns]\nfz = 'F'\n", "convention: expected 'ISO-W' or 'SAE'"),
        ("header = 2\n", "unknown key 'header'"),
        ("[columns\n", "invalid TOML"),
    ],
)
def test_bad_maps_are_one_line(tmp_path, text, needle):
    f = tmp_path / "m.toml"
    f.write_text(text)
    with pytest.raises(MeasurementError) as e:
        load_column_map(f)
    assert needle in str(e.value) and "\n" not in str(e.value), str(e.value)
    with pytest.raises(MeasurementError, match="file not found.*preset: ttc"):
        load_column_map(tmp_path / "none.toml")


@pytest.mark.parametrize(
    ("row", "needle"),
    [
        ("4000,0,5.0,0,100", "column 'alpha': |alpha| = 5 rad, expected <= 1 rad: degrees?"),
        ("4000,0,0,3.0,100", "column 'gamma': |gamma| = 3 rad, expected <= 0.5 rad: degrees?"),
        ("4000,8,0,0,100", "column 'kappa': |kappa| = 8, expected <= 2: per cent?"),
        ("4.0,0,0,0,100", "every load below 100 N (max 4): kN?"),
        ("-4000,0,0,0,100", "expected a load > 0 N, got -4000.0 (all negative: SAE axes?"),
    ],
)
def test_values_in_a_wrong_unit_are_refused(tmp_path, row, needle):
    f = tmp_path / "m.csv"
    f.write_text(f"fz, kappa, alpha, gamma, fx\n{row}\n")
    with pytest.raises(MeasurementError) as e:
        read_measurements(f)
    assert needle in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_the_issues_column_names_with_spaces_and_mz(tmp_path):
    f = tmp_path / "m.csv"
    f.write_text("fz, kappa, alpha, gamma, vx, fx, fy, mz, pressure\n"
                 "4000, 0.05, 0.01, 0.0, 25, 3000, -500, 20, 2.4e5\n")
    m = read_measurements(f)
    assert m.vx[0] == 25.0 and m.mz[0] == 20.0 and m.pressure[0] == 2.4e5 and m.fy[0] == -500.0
    f.write_text("fz,kappa,alpha,vx,fx\n4000,0,0,90,100\n")
    assert read_measurements(f).vx[0] == 90.0  # 90 m/s is plausible, 200 is not
    f.write_text("fz,kappa,alpha,vx,fx\n4000,0,0,200,100\n")
    with pytest.raises(MeasurementError, match=r":2: column 'vx': \|vx\| = 200 m/s.*km/h\?"):
        read_measurements(f)


def test_ttc_preset_is_complete():
    # every channel of the TTC layout is mapped or ignored (an unknown one would be refused)
    p = PRESETS["ttc"]
    mapped = {v.lower() for v in p["columns"].values()}
    assert {n.lower() for n in TTC_NAMES} <= mapped | {i.lower() for i in p["ignore"]}


def test_cli_fit_of_a_ttc_run_file(tmp_path, mf61, shared_tires):
    from typer.testing import CliRunner

    from wheelslip.cli import app

    _write_ttc(tmp_path / "run.dat", mf61, alpha_long=0.0)
    out = tmp_path / "f.tir"
    args = [
        "tire",
        "fit",
        str(tmp_path / "run.dat"),
        "--columns",
        "ttc",
        "--fittyp",
        "61",
        "--start",
        str(shared_tires / "MagicFormula61_Paramerters.tir"),
        "--out",
        str(out),
    ]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    assert "MF 6.1 fit of 46 points (2 loads, 1 cambers)" in r.stdout
    assert "note: column mz read but not fitted" in r.stderr
    back = load(out)
    # the file describes the tested tire: the run's 83 kPa, 40 km/h, loads, and the loaded
    # radius RL (20 cm at every load) as the unloaded radius
    assert back["NOMPRES"] == pytest.approx(83e3) and back["INFLPRES"] == pytest.approx(83e3)
    assert back["LONGVL"] == pytest.approx(40 / 3.6)
    assert back["UNLOADED_RADIUS"] == pytest.approx(0.2)
    assert (back.extra["FZMIN"], back.extra["FZMAX"]) == pytest.approx((1100.0, 1540.0))
    assert "UNLOADED_RADIUS = 0.2: data: loaded radius rl" in out.read_text()
    m = read_measurements(tmp_path / "run.dat", load_column_map("ttc"))
    # the data are the MF 6.1 sample's own forces at 83 kPa; the fitted tire (at the file's
    # INFLPRES, the data's pressure fitted per point) reproduces them to a few N
    assert np.sqrt(np.mean((back.with_pressure(83e3).forces(
        m.fz, m.kappa, m.alpha, m.gamma, m.vx).fy - m.fy) ** 2)) < 5.0
    # a run without a longitudinal sweep at alpha = 0 gives no optimal slip: refused
    _write_ttc(tmp_path / "lat.dat", mf61)
    r = CliRunner().invoke(app, [*args[:2], str(tmp_path / "lat.dat"), *args[3:-2], "--out",
                                 str(tmp_path / "lat.tir")])
    assert r.exit_code == 2 and "no longitudinal sweep" in r.stderr, r.output
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "lat.tir").exists()
    (tmp_path / "bad.toml").write_text("[columns]\nfz = { name = 'FZ', unit = 'stone' }\n")
    r = CliRunner().invoke(app, [*args[:3], "--columns", str(tmp_path / "bad.toml")])
    assert r.exit_code == 2 and r.stderr.startswith("error: ") and "unknown unit" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def _dat_to_mat(dat, mat, with_units=True):
    """The TTC MATLAB variant of a run file: a column vector per channel, ``channel`` structs."""
    from scipy.io import savemat

    lines = dat.read_text().splitlines()
    names, units = lines[1].split("\t"), lines[2].split("\t")
    rows = np.array([[float(v) for v in ln.split("\t")] for ln in lines[3:]])
    content: dict = {n: rows[:, j].reshape(-1, 1) for j, n in enumerate(names)}
    if with_units:
        content["channel"] = np.array([{"name": n, "units": u} for n, u in zip(names, units,
                                                                           strict=True)])
    savemat(mat, content)


def test_ttc_dat_mat_and_split_runs_fit_alike(tmp_path, mf61, shared_tires):
    from typer.testing import CliRunner

    from wheelslip.cli import app

    _write_ttc(tmp_path / "run.dat", mf61, alpha_long=0.0)
    _dat_to_mat(tmp_path / "run.dat", tmp_path / "run.mat")
    m_dat = read_measurements(tmp_path / "run.dat", load_column_map("ttc"))
    m_mat = read_measurements(tmp_path / "run.mat", load_column_map("ttc"))
    for k in ("fz", "kappa", "alpha", "gamma", "vx", "pressure", "fx", "fy", "mz", "rl"):
        assert np.array_equal(getattr(m_dat, k), getattr(m_mat, k)), k
    # the cornering and the drive/brake run as two files
    lines = (tmp_path / "run.dat").read_text().splitlines()
    (tmp_path / "cor.dat").write_text("\n".join(lines[:3] + lines[3:28]) + "\n")
    (tmp_path / "drv.dat").write_text("\n".join(lines[:3] + lines[28:]) + "\n")
    start = str(shared_tires / "MagicFormula61_Paramerters.tir")
    fitted = {}
    for name, files in (("dat", ["run.dat"]), ("mat", ["run.mat"]),
                        ("split", ["cor.dat", "drv.dat"])):
        out = tmp_path / f"{name}.tir"
        r = CliRunner().invoke(app, ["tire", "fit", *[str(tmp_path / f) for f in files],
                                     "--columns", "ttc", "--start", start, "--out", str(out),
                                     "--no-plots"])
        assert r.exit_code == 0, r.output
        assert "fit of 46 points (2 loads, 1 cambers)" in r.stdout
        fitted[name] = load(out)
    for k in ("PDX1", "PKX1", "PDY1", "PKY1", "FNOMIN", "NOMPRES"):
        assert fitted["mat"][k] == fitted["dat"][k] == fitted["split"][k], k
    # a .mat without the channel units the map's units line needs: one line, nothing written
    _dat_to_mat(tmp_path / "run.dat", tmp_path / "nounits.mat", with_units=False)
    r = CliRunner().invoke(app, ["tire", "fit", str(tmp_path / "nounits.mat"), "--columns",
                                 "ttc", "--out", str(tmp_path / "n.tir")])
    assert r.exit_code == 2 and "no units for channel 'ET'" in r.stderr, r.output
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "n.tir").exists()


def test_mat_with_one_channel_struct_of_lists(tmp_path, mf61):
    from scipy.io import savemat

    _write_ttc(tmp_path / "run.dat", mf61, alpha_long=0.0)
    lines = (tmp_path / "run.dat").read_text().splitlines()
    names, units = lines[1].split("\t"), lines[2].split("\t")
    rows = np.array([[float(v) for v in ln.split("\t")] for ln in lines[3:]])
    content: dict = {n: rows[:, j].reshape(-1, 1) for j, n in enumerate(names)}
    content["channel"] = {"name": np.array(names, dtype=object),
                          "units": np.array(units, dtype=object)}
    savemat(tmp_path / "run.mat", content)
    m = read_measurements(tmp_path / "run.mat", load_column_map("ttc"))
    ref = read_measurements(tmp_path / "run.dat", load_column_map("ttc"))
    assert np.array_equal(m.fy, ref.fy) and np.array_equal(m.alpha, ref.alpha)
