"""MF 6.1/6.2: hand-written book equations (oracle), reduction to MF 5.2, pressure and camber
physics, relaxation lengths, rolling resistance, loader and file round trip."""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest
from tire_cases import make_tire

from wheelslip.errors import ConfigError, TireFileError
from wheelslip.tire import MagicFormula52, MagicFormula61, load, optimal_slip, save
from wheelslip.tire import coefficients as C
from wheelslip.tire import kernel as K

MF61_FILE = "MagicFormula61_Paramerters.tir"
BOOK_FILE = "PacejkaBook_Defaults.tir"


def _load(path) -> MagicFormula52:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load(path)


@pytest.fixture(scope="module")
def mf61(shared_tires) -> MagicFormula61:
    return _load(shared_tires / MF61_FILE)


def _rich61(base: MagicFormula61) -> MagicFormula61:
    """The sample file at 15 % over nominal pressure, every shift, scaling and MF 6 term on."""
    return base.with_coefficients(
        INFLPRES=1.15 * base["NOMPRES"], PHX1=0.004, PHX2=-0.002, PVX1=0.02, PVX2=-0.01,
        PHY1=0.003, PHY2=0.002, PVY1=0.01, PVY2=0.005, PEX4=0.2, RHX1=0.01, RHY1=0.004,
        RHY2=0.002, RVY1=0.05, RVY2=0.01, RVY3=-0.2, RVY5=1.9, RVY6=10.0, QSY2=0.01, QSY5=0.02,
        QSY6=0.01, LMUX=0.9, LMUY=0.85, LKX=1.1, LKY=0.95, LKYC=1.2, LCX=1.02, LCY=0.98,
        LEX=0.9, LEY=1.1, LHX=1.2, LHY=0.8, LVX=0.7, LVY=1.2, LXAL=1.1, LYKA=0.9, LVYKA=1.2,
        LFZO=1.05, LMY=1.3,
    )


def _hand_mf61(c: dict, fz: float, kappa: float, alpha: float, gamma: float):
    """MF 6.1 combined slip written out from Pacejka, Tire and Vehicle Dynamics 3rd ed.,
    eqs. 4.E1-4.E67 (no turn slip: all zeta = 1; vx > VXLOW), scalar by scalar, with
    sin(PKY4 atan x) and cos(atan x) as the book writes them. Returns (Fx0, Fy0, Fx, Fy)."""
    fz0 = c["FNOMIN"] * c["LFZO"]  # 4.E1
    dfz = (fz - fz0) / fz0  # 4.E2a
    dpi = (c["INFLPRES"] - c["NOMPRES"]) / c["NOMPRES"]  # 4.E2b
    a = math.tan(alpha)  # 4.E3 (vx > 0)
    g = math.sin(gamma)  # 4.E4
    sgn = lambda x: 1.0 if x >= 0 else -1.0  # noqa: E731
    eps = 1e-6
    # --- Fx0 (4.E9-4.E18)
    cx = c["PCX1"] * c["LCX"]
    mux = ((c["PDX1"] + c["PDX2"] * dfz) * (1 + c["PPX3"] * dpi + c["PPX4"] * dpi**2)
           * (1 - c["PDX3"] * gamma**2) * c["LMUX"])
    dx = mux * fz
    kxk = (fz * (c["PKX1"] + c["PKX2"] * dfz) * math.exp(c["PKX3"] * dfz)
           * (1 + c["PPX1"] * dpi + c["PPX2"] * dpi**2) * c["LKX"])
    bx = kxk / (cx * dx + eps * sgn(dx))
    shx = (c["PHX1"] + c["PHX2"] * dfz) * c["LHX"]
    svx = fz * (c["PVX1"] + c["PVX2"] * dfz) * c["LVX"] * c["LMUX"]  # lambda'_mux, A_mu = 1
    kx = kappa + shx
    ex = min(1.0, (c["PEX1"] + c["PEX2"] * dfz + c["PEX3"] * dfz**2)
             * (1 - c["PEX4"] * sgn(kx)) * c["LEX"])
    fx0 = dx * math.sin(cx * math.atan(bx * kx - ex * (bx * kx - math.atan(bx * kx)))) + svx
    # --- Fy0 (4.E19-4.E30)
    x = fz / fz0 / ((c["PKY2"] + c["PKY5"] * g**2) * (1 + c["PPY2"] * dpi))
    kya = (c["PKY1"] * fz0 * (1 + c["PPY1"] * dpi) * (1 - c["PKY3"] * abs(g))
           * math.sin(c["PKY4"] * math.atan(x)) * c["LKY"])
    svyg = fz * (c["PVY3"] + c["PVY4"] * dfz) * g * c["LKYC"] * c["LMUY"]
    svy = fz * (c["PVY1"] + c["PVY2"] * dfz) * c["LVY"] * c["LMUY"] + svyg
    kyg0 = fz * (c["PKY6"] + c["PKY7"] * dfz) * (1 + c["PPY5"] * dpi) * c["LKYC"]
    shy = (c["PHY1"] + c["PHY2"] * dfz) * c["LHY"] + (kyg0 * g - svyg) / (kya + eps * sgn(kya))
    ay = a + shy
    cy = c["PCY1"] * c["LCY"]
    muy = ((c["PDY1"] + c["PDY2"] * dfz) * (1 + c["PPY3"] * dpi + c["PPY4"] * dpi**2)
           * (1 - c["PDY3"] * g**2) * c["LMUY"])
    dy = muy * fz
    ey = min(1.0, (c["PEY1"] + c["PEY2"] * dfz) * c["LEY"]
             * (1 + c["PEY5"] * g**2 - (c["PEY3"] + c["PEY4"] * g) * sgn(ay)))
    by = kya / (cy * dy + eps * sgn(dy))
    fy0 = dy * math.sin(cy * math.atan(by * ay - ey * (by * ay - math.atan(by * ay)))) + svy

    def w(b, cc, e, x):
        return math.cos(cc * math.atan(b * x - e * (b * x - math.atan(b * x))))

    # --- combined Fx (4.E50-4.E57)
    bxa = (c["RBX1"] + c["RBX3"] * g**2) * math.cos(math.atan(c["RBX2"] * kappa)) * c["LXAL"]
    cxa, exa, shxa = c["RCX1"], min(1.0, c["REX1"] + c["REX2"] * dfz), c["RHX1"]
    fx = w(bxa, cxa, exa, a + shxa) / w(bxa, cxa, exa, shxa) * fx0
    # --- combined Fy (4.E58-4.E67)
    byk = ((c["RBY1"] + c["RBY4"] * g**2) * math.cos(math.atan(c["RBY2"] * (a - c["RBY3"])))
           * c["LYKA"])
    cyk, eyk = c["RCY1"], min(1.0, c["REY1"] + c["REY2"] * dfz)
    shyk = c["RHY1"] + c["RHY2"] * dfz
    gyk = w(byk, cyk, eyk, kappa + shyk) / w(byk, cyk, eyk, shyk)
    dvyk = (muy * fz * (c["RVY1"] + c["RVY2"] * dfz + c["RVY3"] * g)
            * math.cos(math.atan(c["RVY4"] * a)))
    svyk = dvyk * math.sin(c["RVY5"] * math.atan(c["RVY6"] * kappa)) * c["LVYKA"]
    return fx0, fy0, fx, gyk * fy0 + svyk


POINTS = [
    (6752.0, 0.0, 0.0, 0.0),
    (6752.0, 0.05, 0.0, 0.0),
    (4000.0, -0.12, 0.04, 0.02),
    (9000.0, 0.3, -0.15, -0.05),
    (2000.0, -0.02, 0.2, 0.08),
    (5200.0, 0.8, 0.5, 0.0),
    (3000.0, -1.0, -0.3, 0.1),
]


@pytest.mark.parametrize("rich", [False, True])
@pytest.mark.parametrize(("fz", "kappa", "alpha", "gamma"), POINTS)
def test_forces_equal_hand_written_book_equations(mf61, rich, fz, kappa, alpha, gamma):
    tire = _rich61(mf61) if rich else mf61
    fx0, fy0, fx, fy = _hand_mf61(dict(tire.coefficients), fz, kappa, alpha, gamma)
    f = tire.forces(fz, kappa, alpha, gamma, vx=20.0)
    scale = 1e-9 * fz  # 1e-9 N per N of load where a force crosses zero
    assert float(f.fx) == pytest.approx(fx, rel=1e-12, abs=scale)
    assert float(f.fy) == pytest.approx(fy, rel=1e-12, abs=scale)
    assert float(tire.fx_pure(fz, kappa, gamma)) == pytest.approx(fx0, rel=1e-12, abs=scale)
    assert float(tire.fy_pure(fz, alpha, gamma)) == pytest.approx(fy0, rel=1e-12, abs=scale)


def test_oracle_is_not_mf52(mf61):
    # the MF 6 terms matter: the MF 5.2 equations on the same numbers give other forces
    t = _rich61(mf61)
    c = dict(t.coefficients)
    as52 = MagicFormula52({**c, "FITTYP": 6}, _warn=False)
    f6 = t.forces(4000.0, -0.12, 0.04, 0.02)
    f5 = as52.forces(4000.0, -0.12, 0.04, 0.02)
    assert abs(float(f6.fx - f5.fx)) > 10.0 and abs(float(f6.fy - f5.fy)) > 10.0


def test_mf6_with_mf52_coefficients_equals_mf52(rich_tire):
    # MF 6.1 with its extra terms neutral (PKY4 = 2, no pressure or MF 6 camber terms) and no
    # camber is the MF 5.2 model: one kernel, the shared structure evaluated the same way
    c = dict(rich_tire.coefficients)
    as6 = MagicFormula61(
        {**c, "FITTYP": 61, "NOMPRES": 2e5, "INFLPRES": 2e5, "LONGITUDINAL_STIFFNESS": 4e5,
         "LATERAL_STIFFNESS": 2e5}, _warn=False,
    )
    rng = np.random.default_rng(5)
    n = 3000
    fz = rng.uniform(200.0, 9000.0, n)
    k = rng.uniform(-1.0, 1.0, n) ** 3
    a = rng.uniform(-0.5, 0.5, n)
    vx = rng.uniform(-30.0, 60.0, n)
    f6 = as6.forces(fz, k, a, 0.0, vx)
    f5 = rich_tire.forces(fz, k, a, 0.0, vx)
    assert np.allclose(f6.fx, f5.fx, rtol=1e-12, atol=1e-9)
    assert np.allclose(f6.fy, f5.fy, rtol=1e-12, atol=1e-9)
    # ... and PKY4 really enters (the test can fail)
    f6b = as6.with_coefficients(PKY4=1.8).forces(fz, k, a, 0.0, vx)
    assert not np.allclose(f6b.fy, f5.fy, rtol=1e-6)


def test_kernel_scalar_array_and_parallel_agree(mf61):
    t = _rich61(mf61)
    p = t.packed
    rng = np.random.default_rng(2)
    n = 2000
    fz = rng.uniform(-500.0, 12000.0, n)
    k = rng.uniform(-1.0, 1.0, n) ** 3
    a = rng.uniform(-0.6, 0.6, n)
    g = rng.uniform(-0.1, 0.1, n)
    vx = np.concatenate([rng.uniform(-2.0, 2.0, n // 4), rng.uniform(0.5, 80.0, n - n // 4)])
    ox, oy, px, py = (np.empty(n) for _ in range(4))
    K.combined_forces_array(p, fz, k, a, g, vx, ox, oy)
    K.combined_forces_array_parallel(p, fz, k, a, g, vx, px, py)
    assert np.array_equal(ox, px) and np.array_equal(oy, py)
    for i in range(0, n, 37):
        assert K.combined_forces(p, fz[i], k[i], a[i], g[i], vx[i]) == (ox[i], oy[i])
    assert np.all(np.isfinite(ox)) and np.all(ox[fz <= 0] == 0.0) and np.all(oy[fz <= 0] == 0.0)


def test_low_speed_reduction_of_shifts(mf61):
    # below VXLOW the shifts fade with (1 - W): at standstill, zero slip gives zero force
    t = _rich61(mf61)
    f = t.forces(5000.0, 0.0, 0.0, 0.0, vx=0.0)
    assert float(f.fx) == 0.0 and float(f.fy) == 0.0
    assert abs(float(t.forces(5000.0, 0.0, 0.0, 0.0, vx=20.0).fy)) > 10.0


def _peak_fx(t, fz):
    k = np.linspace(0.0, 0.6, 60001)
    return np.max(t.forces(fz, k, 0.0).fx)


def test_inflation_pressure_scales_peak_friction_and_slip_stiffness(mf61):
    # no shifts: peak Fx0 = Dx = mux Fz (C > 1), slope at 0 = Kx; the pressure factors of
    # 4.E13/4.E15 multiply them, read off the force curves
    t0 = mf61.with_coefficients(PHX1=0.0, PHX2=0.0, PVX1=0.0, PVX2=0.0)
    p0 = t0["NOMPRES"]
    for ratio in (0.8, 1.25):
        t = t0.with_pressure(ratio * p0)
        dpi = ratio - 1.0
        fz = 5000.0
        assert _peak_fx(t, fz) / _peak_fx(t0, fz) == pytest.approx(
            1 + t["PPX3"] * dpi + t["PPX4"] * dpi**2, rel=1e-7
        )
        h = 1e-6
        slope = (t.fx_pure(fz, h) - t.fx_pure(fz, -h)) / (2 * h)
        slope0 = (t0.fx_pure(fz, h) - t0.fx_pure(fz, -h)) / (2 * h)
        assert float(slope / slope0) == pytest.approx(
            1 + t["PPX1"] * dpi + t["PPX2"] * dpi**2, rel=1e-6
        )
        assert float(slope) == pytest.approx(float(t.slip_stiffness(fz)), rel=1e-6)
    assert t.pressure == 1.25 * p0 and t0.pressure == p0
    with pytest.raises(TireFileError, match="INFLPRES: expected > 0"):
        t0.with_pressure(-1.0)


def test_camber_stiffness_is_the_slope_of_fy_in_camber(mf61):
    # 4.E30: Kyg0 = dFy0/dgamma at alpha = gamma = 0 (with SHy, SVy from load zeroed)
    t = mf61.with_coefficients(PHY1=0.0, PHY2=0.0, PVY1=0.0, PVY2=0.0, INFLPRES=2.4e5)
    c = t.coefficients
    fz = 5500.0
    fz0 = c["FNOMIN"]
    dfz = (fz - fz0) / fz0
    dpi = (c["INFLPRES"] - c["NOMPRES"]) / c["NOMPRES"]
    kyg0 = fz * (c["PKY6"] + c["PKY7"] * dfz) * (1 + c["PPY5"] * dpi) * c["LKYC"]
    h = 1e-6
    slope = float((t.fy_pure(fz, 0.0, h) - t.fy_pure(fz, 0.0, -h)) / (2 * h))
    assert slope == pytest.approx(kyg0, rel=1e-6)
    assert abs(kyg0) > 1000.0  # a real camber force in this file


def test_cornering_stiffness_is_the_slope_of_fy(mf61):
    t = mf61.with_coefficients(PHY1=0.0, PHY2=0.0, PVY1=0.0, PVY2=0.0, INFLPRES=2.9e5)
    h = 1e-7
    for fz in (2000.0, 6752.0, 10000.0):
        slope = float((t.fy_pure(fz, h) - t.fy_pure(fz, -h)) / (2 * h))
        assert slope == pytest.approx(float(t.cornering_stiffness(fz)), rel=1e-6)
        assert slope < 0.0  # ISO-W: positive alpha, negative Fy (here PKY1 > 0, PKY4 < 0)


def test_relaxation_lengths_are_slip_over_carcass_stiffness(mf61):
    t = mf61.with_coefficients(INFLPRES=2.3e5)
    c = t.coefficients
    fz = 4500.0
    dfz = (fz - c["FNOMIN"]) / c["FNOMIN"]
    dpi = (c["INFLPRES"] - c["NOMPRES"]) / c["NOMPRES"]
    cx = c["LONGITUDINAL_STIFFNESS"] * (1 + c["PCFX1"] * dfz + c["PCFX2"] * dfz**2) * (
        1 + c["PCFX3"] * dpi
    )
    cy = c["LATERAL_STIFFNESS"] * (1 + c["PCFY1"] * dfz + c["PCFY2"] * dfz**2) * (
        1 + c["PCFY3"] * dpi
    )
    sk, sa = t.relaxation_lengths(fz)
    assert float(sk) == pytest.approx(float(t.slip_stiffness(fz)) / cx, rel=1e-13)
    assert float(sa) == pytest.approx(-float(t.cornering_stiffness(fz)) / cy, rel=1e-13)
    assert 0.05 < float(sk) < 1.0 and 0.05 < float(sa) < 1.0
    # a wheel in the air keeps positive lengths (the transient-slip ODE divides by them)
    sk0, sa0 = K.relaxation_lengths(t.packed, 0.0, 0.0)
    assert sk0 > 0.0 and sa0 > 0.0


def test_rolling_resistance_moment_hand_formula(mf61):
    t = _rich61(mf61)
    c = t.coefficients
    fz, fx, vx, gam = 5000.0, 900.0, 25.0, 0.04
    fz0, v = c["FNOMIN"], vx / c["LONGVL"]
    # Besselink, Schmeitz & Pacejka 2010, eq. (A48)
    expected = -c["UNLOADED_RADIUS"] * fz0 * c["LMY"] * (
        c["QSY1"] + c["QSY2"] * fx / fz0 + c["QSY3"] * abs(v) + c["QSY4"] * v**4
        + (c["QSY5"] + c["QSY6"] * fz / fz0) * gam**2
    ) * (fz / fz0) ** c["QSY7"] * (c["INFLPRES"] / c["NOMPRES"]) ** c["QSY8"]
    got = float(t.rolling_resistance_moment(fz, fx, vx, gam))
    assert got == pytest.approx(expected, rel=1e-13)
    assert float(t.rolling_resistance_moment(fz, fx, -vx, gam)) == pytest.approx(-expected)
    assert float(t.rolling_resistance_moment(fz, fx, 0.0)) == 0.0
    assert float(t.rolling_resistance_moment(0.0, fx, vx)) == 0.0


def test_effective_rolling_radius_with_pressure(mf61):
    t = mf61.with_coefficients(INFLPRES=3.0e5)
    c = t.coefficients
    fz, om = 5000.0, 70.0
    dpi = (c["INFLPRES"] - c["NOMPRES"]) / c["NOMPRES"]
    cz = c["VERTICAL_STIFFNESS"] * (1 + c["PFZ1"] * dpi)  # Besselink et al. eq. (5)
    r_om = c["UNLOADED_RADIUS"] * (c["Q_RE0"] + c["Q_V1"] * (om * c["UNLOADED_RADIUS"]
                                                             / c["LONGVL"]) ** 2)
    re = r_om - c["FNOMIN"] / cz * (
        c["DREFF"] * math.atan(c["BREFF"] * fz / c["FNOMIN"]) + c["FREFF"] * fz / c["FNOMIN"]
    )  # eq. (7)
    assert float(t.effective_rolling_radius(fz, om)) == pytest.approx(re, rel=1e-13)
    # higher pressure, stiffer tire, larger radius under load
    assert float(t.effective_rolling_radius(fz, om)) > float(mf61.effective_rolling_radius(fz, om))


def test_peak_friction_and_optimal_slip(mf61):
    t = mf61.with_coefficients(PHX1=0.0, PHX2=0.0, PVX1=0.0, PVX2=0.0)
    mux, muy = t.peak_friction(5000.0)
    opt = optimal_slip(t, 5000.0)
    assert float(opt.fx_peak) == pytest.approx(float(mux) * 5000.0, rel=1e-9)
    assert 0.01 < float(opt.kappa_iso) < 0.3
    assert 0.5 < float(muy) < 2.0


# ---- loader, files ----------------------------------------------------------------------
def test_load_returns_the_version_of_the_file(shared_tires):
    t52 = _load(shared_tires / "MagicFormula52_Paramerters.tir")
    assert type(t52) is MagicFormula52 and t52.version == "5.2"
    for name in (MF61_FILE, BOOK_FILE):
        t = _load(shared_tires / name)
        assert type(t) is MagicFormula61 and t.version == "6.1" and t.fittyp == 61
    t = _load(shared_tires / BOOK_FILE)
    assert t["NOMPRES"] == 220000.0 and t["PKY4"] == 2.0 and t["LONGITUDINAL_STIFFNESS"] == 4e5


def test_mf62_reads_as_mf61_equations(shared_tires, tmp_path):
    text = (shared_tires / MF61_FILE).read_bytes().decode("latin-1")
    f62 = tmp_path / "t62.tir"
    f62.write_text(re.sub(r"FITTYP(\s*)= 61", r"FITTYP\1= 62", text))
    t62, t61 = _load(f62), _load(shared_tires / MF61_FILE)
    assert t62.version == "6.2" and t62.fittyp == 62
    assert np.array_equal(t62.forces(5000.0, 0.1, 0.05).fx, t61.forces(5000.0, 0.1, 0.05).fx)


def test_mf61_warning_lists_only_its_own_missing_keys(shared_tires):
    with pytest.warns(UserWarning, match="MF 6.1 coefficients missing") as rec:
        load(shared_tires / MF61_FILE)
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert "KVLOW0" in msg and "PTX1" not in msg and "LGAX" not in msg and "PHY3" not in msg


@pytest.mark.parametrize("key", ["NOMPRES", "LONGITUDINAL_STIFFNESS", "LATERAL_STIFFNESS"])
def test_missing_mf6_required_key_names_key_and_line(shared_tires, tmp_path, key):
    text = (shared_tires / MF61_FILE).read_bytes().decode("latin-1")
    bad = tmp_path / "bad.tir"
    bad.write_text("\n".join(ln for ln in text.splitlines() if not ln.startswith(key + " ")))
    with pytest.raises(TireFileError, match=rf"bad\.tir:\d+: missing required coefficient {key}"):
        load(bad)


def test_inflpres_defaults_to_nompres(shared_tires, tmp_path):
    text = (shared_tires / BOOK_FILE).read_bytes().decode("latin-1")
    f = tmp_path / "nop.tir"
    f.write_text("\n".join(ln for ln in text.splitlines() if not ln.startswith("INFLPRES")))
    with pytest.warns(UserWarning, match="INFLPRES=220000"):
        t = load(f)
    assert t.pressure == t["NOMPRES"] == 220000.0


def test_scaling_factors_are_those_of_the_version(mf61, rich_tire):
    assert mf61.with_scaling(LKYC=0.5)["LKYC"] == 0.5
    with pytest.raises(ConfigError, match=r"unknown MF 6.1 scaling factor 'LGAX'"):
        mf61.with_scaling(LGAX=0.9)
    with pytest.raises(ConfigError, match=r"unknown MF 5.2 scaling factor 'LKYC'"):
        rich_tire.with_scaling(LKYC=0.9)
    assert isinstance(mf61.with_scaling(LMUX=0.6), MagicFormula61)


def test_mf61_round_trip_writes_only_its_version(mf61, tmp_path):
    t = _rich61(mf61)
    out = tmp_path / "rt.tir"
    save(t, out)
    text = out.read_text()
    back = load(out)
    assert type(back) is MagicFormula61 and back == t
    assert np.array_equal(back.packed, t.packed)
    for key in ("PTX1", "LGAX", "PHY3"):
        assert not re.search(rf"^{key}\s*=", text, re.M), key
    assert re.search(r"^PPY5\s*=", text, re.M) and re.search(r"^FITTYP\s*=\s*61", text, re.M)
    t52 = make_tire()
    save(t52, tmp_path / "rt52.tir")
    text52 = (tmp_path / "rt52.tir").read_text()
    assert not re.search(r"^(PPX1|NOMPRES|LKYC)\s*=", text52, re.M)
    assert load(tmp_path / "rt52.tir") == t52


def test_mf52_class_reads_any_version_mf61_class_only_mf6(shared_tires, mf61):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert isinstance(load(shared_tires / MF61_FILE), MagicFormula61)
    with pytest.raises(TireFileError, match=r"FITTYP = 6: 6 is MF 5.2.*load\(\)"):
        load(shared_tires / "MagicFormula52_Paramerters.tir", MagicFormula61)
    with pytest.raises(TireFileError, match=r"FITTYP: 61 is MF 6.1.*load\(\)"):
        MagicFormula52(dict(mf61.coefficients), _warn=False)


def test_packed_layout_keeps_mf52_indices():
    # the MF 5.2 block is unchanged (the simulator and exported code index it)
    assert C.NAMES.index("QSY4") == 101 and C.FITTYP == 102
    assert C.N_COEF == len(C.NAMES) and set(C.MF6_ONLY).isdisjoint(C.MF52_ONLY)
    assert set(C.names_for(61)) | C.MF52_ONLY == set(C.NAMES)
    assert set(C.names_for(6)) | C.MF6_ONLY == set(C.NAMES)


def test_config_tire_file_accepts_mf61_and_the_car_runs(shared_tires, tmp_path):
    from wheelslip.setup.config import load_config
    from wheelslip.sim.runner import simulate

    cfg_file = tmp_path / "car.toml"
    cfg_file.write_text(f'[tire]\nfile = "{shared_tires / MF61_FILE}"\nLMUX = 0.9\n')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cfg = load_config(cfg_file)
        tire = cfg.make_tire()
        assert isinstance(tire, MagicFormula61) and tire["LMUX"] == 0.9
        res = simulate("launch", controller="none", config=cfg, duration=2.0)
    vx = np.asarray(res.to_pandas()["vx"])
    assert np.all(np.isfinite(vx)) and vx[-1] > vx[0] + 5.0  # it accelerates on MF 6.1 tires


def test_bench_mf61_tire_runs_the_mf6_branch():
    from wheelslip import bench
    from wheelslip.tire import load_default

    t = bench.mf61_bench_tire()
    assert t.version == "6.1" and t.pressure != t["NOMPRES"] and K.is_mf6(t.packed)
    d = load_default()
    assert float(t.forces(3000.0, 0.05, 0.02).fx) != float(d.forces(3000.0, 0.05, 0.02).fx)
    assert bench.tire_evals_per_s(n=2000, tire=t) > 0.0


@pytest.mark.parametrize("fittyp", [6, 61])
def test_speed_dependent_friction_is_refused_not_ignored(mf61, rich_tire, fittyp):
    t = mf61 if fittyp == 61 else rich_tire
    assert np.array_equal(t.with_coefficients(LMUV=0.0).packed, t.packed)
    with pytest.raises(TireFileError, match=r"LMUV: expected 0 .*got 0.1"):
        t.with_coefficients(LMUV=0.1)
