"""MF 5.2 equations: hand-written published formulas, peaks, symmetry, scaling, load sensitivity."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tire_cases import RICH, RICH_SCALING, make_tire, symmetric_tire

from wheelslip.errors import ConfigError
from wheelslip.tire import MagicFormula52, optimal_slip
from wheelslip.tire import coefficients as C


def _hand_mf52(c: dict, fz: float, kappa: float, alpha: float, gamma: float):
    """MF 5.2 combined slip written out from Pacejka 2nd ed. (4.E1-4.E67, PAC2002 variant),
    scalar by scalar, with sin(2 atan x) and cos(atan x) as written in the book."""
    fz0 = c["FNOMIN"] * c["LFZO"]
    dfz = (fz - fz0) / fz0
    a = math.tan(alpha)  # alpha* (vx > 0)
    g = math.sin(gamma)  # gamma*
    gx, gy = g * c["LGAX"], g * c["LGAY"]
    sgn = lambda x: 1.0 if x >= 0 else -1.0  # noqa: E731
    # Fx0
    shx = (c["PHX1"] + c["PHX2"] * dfz) * c["LHX"]
    kx = kappa + shx
    cx = c["PCX1"] * c["LCX"]
    dx = (c["PDX1"] + c["PDX2"] * dfz) * (1 - c["PDX3"] * gx**2) * c["LMUX"] * fz
    ex = min(1.0, (c["PEX1"] + c["PEX2"] * dfz + c["PEX3"] * dfz**2)
             * (1 - c["PEX4"] * sgn(kx)) * c["LEX"])
    kxk = fz * (c["PKX1"] + c["PKX2"] * dfz) * math.exp(c["PKX3"] * dfz) * c["LKX"]
    bx = kxk / (cx * dx + 1e-6)  # (4.E16), eps_x = 1e-6 (dx > 0 here)
    svx = fz * (c["PVX1"] + c["PVX2"] * dfz) * c["LVX"] * c["LMUX"]
    fx0 = dx * math.sin(cx * math.atan(bx * kx - ex * (bx * kx - math.atan(bx * kx)))) + svx
    # Fy0
    shy = (c["PHY1"] + c["PHY2"] * dfz) * c["LHY"] + c["PHY3"] * gy
    ay = a + shy
    cy = c["PCY1"] * c["LCY"]
    muy = (c["PDY1"] + c["PDY2"] * dfz) * (1 - c["PDY3"] * gy**2) * c["LMUY"]
    dy = muy * fz
    ey = min(1.0, (c["PEY1"] + c["PEY2"] * dfz) * (1 - (c["PEY3"] + c["PEY4"] * gy) * sgn(ay))
             * c["LEY"])
    ky = (c["PKY1"] * c["FNOMIN"] * math.sin(2 * math.atan(fz / (c["PKY2"] * c["FNOMIN"]
          * c["LFZO"]))) * (1 - c["PKY3"] * abs(gy)) * c["LFZO"] * c["LKY"])
    by = ky / (cy * dy + 1e-6)  # (4.E26), eps_y = 1e-6
    svy = (
        fz
        * ((c["PVY1"] + c["PVY2"] * dfz) * c["LVY"] + (c["PVY3"] + c["PVY4"] * dfz) * gy)
        * c["LMUY"]
    )
    fy0 = dy * math.sin(cy * math.atan(by * ay - ey * (by * ay - math.atan(by * ay)))) + svy
    # combined Fx
    bxa = c["RBX1"] * math.cos(math.atan(c["RBX2"] * kappa)) * c["LXAL"]
    cxa, exa, shxa = c["RCX1"], min(1.0, c["REX1"] + c["REX2"] * dfz), c["RHX1"]
    as_ = a + shxa

    def w(b, cc, e, x):
        return math.cos(cc * math.atan(b * x - e * (b * x - math.atan(b * x))))

    fx = w(bxa, cxa, exa, as_) / w(bxa, cxa, exa, shxa) * fx0
    # combined Fy
    byk = c["RBY1"] * math.cos(math.atan(c["RBY2"] * (a - c["RBY3"]))) * c["LYKA"]
    cyk, eyk = c["RCY1"], min(1.0, c["REY1"] + c["REY2"] * dfz)
    shyk = c["RHY1"] + c["RHY2"] * dfz
    gyk = w(byk, cyk, eyk, kappa + shyk) / w(byk, cyk, eyk, shyk)
    dvyk = (
        muy
        * fz
        * (c["RVY1"] + c["RVY2"] * dfz + c["RVY3"] * gy)
        * math.cos(math.atan(c["RVY4"] * a))
    )
    svyk = dvyk * math.sin(c["RVY5"] * math.atan(c["RVY6"] * kappa)) * c["LVYKA"]
    return fx0, fy0, fx, gyk * fy0 + svyk


POINTS = [
    (4000.0, 0.0, 0.0, 0.0),
    (4000.0, 0.05, 0.0, 0.0),
    (3000.0, -0.12, 0.04, 0.02),
    (6000.0, 0.3, -0.15, -0.05),
    (1500.0, -0.02, 0.2, 0.08),
    (5200.0, 0.8, 0.5, 0.0),
]


@pytest.mark.parametrize(("fz", "kappa", "alpha", "gamma"), POINTS)
def test_forces_equal_hand_written_published_equations(rich_tire, fz, kappa, alpha, gamma):
    c = {**dict(rich_tire.coefficients)}
    fx0, fy0, fx, fy = _hand_mf52(c, fz, kappa, alpha, gamma)
    f = rich_tire.forces(fz, kappa, alpha, gamma, vx=20.0)
    assert float(f.fx) == pytest.approx(fx, rel=1e-12, abs=1e-9)
    assert float(f.fy) == pytest.approx(fy, rel=1e-12, abs=1e-9)
    assert float(rich_tire.fx_pure(fz, kappa, gamma)) == pytest.approx(fx0, rel=1e-12, abs=1e-9)
    assert float(rich_tire.fy_pure(fz, alpha, gamma)) == pytest.approx(fy0, rel=1e-12, abs=1e-9)


def test_textbook_point_by_hand():
    # Only B, C, D, E at the nominal load: Fx = D sin(C atan(B k - E (B k - atan(B k)))).
    t = make_tire(PDX2=0, PDX3=0, PEX2=0, PEX3=0, PEX4=0, PKX2=0, PKX3=0, PHX1=0, PHX2=0, PVX1=0,
                  PVX2=0)
    d, cc, e = 1.2 * 4000.0, 1.6, 0.2
    b = 20.0 * 4000.0 / (cc * d)  # = 10.4166...
    assert b == pytest.approx(10.416666666666666)
    bk = b * 0.05
    expected = d * math.sin(cc * math.atan(bk - e * (bk - math.atan(bk))))
    # the only deviation from the textbook is eps_x = 1e-6 N in B = K/(C D + eps): ~1e-10
    assert float(t.fx_pure(4000.0, 0.05)) == pytest.approx(expected, rel=1e-9)
    assert 3000.0 < expected < 4800.0  # sanity of the hand value itself (about 3.4 kN)


def test_peak_force_and_slip_closed_form():
    # With E = 0 and no shifts the peak is at B k = tan(pi / (2 C)) and equals D.
    t = symmetric_tire(PEX1=0, PEX2=0, PEX3=0, PDX2=0, PKX2=0, PKX3=0)
    d, cc = 1.2 * 4000.0, 1.6
    b = 20.0 * 4000.0 / (cc * d)
    k_star = math.tan(math.pi / (2 * cc)) / b
    opt = optimal_slip(t, 4000.0)
    assert float(opt.kappa_iso) == pytest.approx(k_star, rel=1e-6)
    assert float(opt.fx_peak) == pytest.approx(d, rel=1e-12)
    brk = optimal_slip(t, 4000.0, braking=True)
    assert float(brk.kappa_iso) == pytest.approx(-k_star, rel=1e-6)
    assert float(brk.kappa_paper) == pytest.approx(-k_star, rel=1e-6)
    assert float(brk.fx_peak) == pytest.approx(-d, rel=1e-12)
    # driving definition of the paper: s = k/(1+k)
    assert float(opt.kappa_paper) == pytest.approx(k_star / (1 + k_star), rel=1e-6)


def test_symmetry_without_offsets():
    t = symmetric_tire()
    k = np.linspace(0.0, 0.6, 31)
    a = np.linspace(0.0, 0.4, 21)
    fx_pos = t.forces(3500.0, k, 0.0).fx
    fx_neg = t.forces(3500.0, -k, 0.0).fx
    assert np.allclose(fx_neg, -fx_pos, rtol=1e-13, atol=1e-9)
    fy_pos = t.forces(3500.0, 0.0, a).fy
    fy_neg = t.forces(3500.0, 0.0, -a).fy
    assert np.allclose(fy_neg, -fy_pos, rtol=1e-13, atol=1e-9)
    assert np.all(fy_pos[1:] < 0.0)  # ISO-W: positive alpha, negative Fy (PKY1 < 0)
    # and the rich tire is *not* symmetric (the test can fail)
    r = make_tire()
    assert not np.allclose(r.forces(3500.0, -k, 0.0).fx, -r.forces(3500.0, k, 0.0).fx)


def test_combined_slip_reduces_forces(rich_tire):
    k = np.linspace(-0.5, 0.5, 41)[:, None]
    a = np.linspace(-0.3, 0.3, 25)[None, :]
    t = symmetric_tire(**RICH_SCALING)
    f = t.forces(4000.0, k, a)
    assert np.all(np.abs(f.fx) <= np.abs(t.forces(4000.0, k, 0.0).fx) + 1e-9)
    assert np.all(np.abs(f.fy) <= np.abs(t.forces(4000.0, 0.0, a).fy) + 1e-9)
    # strictly smaller away from the axes
    assert np.abs(f.fx[30, 20]) < 0.9 * np.abs(t.forces(4000.0, k[30, 0], 0.0).fx)


def test_friction_scaling_halves_the_peak():
    t = make_tire()
    half = t.with_scaling(LMUX=0.5, LMUY=0.5)
    assert half is not t and t["LMUX"] == 1.0 and half["LMUX"] == 0.5
    p1 = optimal_slip(t, 4000.0).fx_peak
    p2 = optimal_slip(half, 4000.0).fx_peak
    assert float(p2 / p1) == pytest.approx(0.5, rel=1e-9)
    a = np.linspace(0, 0.5, 2001)
    assert np.max(np.abs(half.forces(4000.0, 0.0, a).fy)) == pytest.approx(
        0.5 * np.max(np.abs(t.forces(4000.0, 0.0, a).fy)), rel=1e-6
    )
    # optimal_slip's mu is the same thing
    assert float(optimal_slip(t, 4000.0, mu=0.5).fx_peak) == pytest.approx(float(p2), rel=1e-12)


def test_load_sensitivity_peak_mu_falls_with_load():
    t = symmetric_tire()
    assert t["PDX2"] < 0
    fz = np.array([1000.0, 2000.0, 4000.0, 6000.0, 8000.0])
    mu_peak = optimal_slip(t, fz).fx_peak / fz
    assert np.all(np.diff(mu_peak) < 0)
    flat = t.with_coefficients(PDX2=0.0, PVX1=0.0)
    mu_flat = optimal_slip(flat, fz).fx_peak / fz
    assert np.allclose(mu_flat, mu_flat[0], rtol=1e-9)


def test_zero_and_negative_load_gives_zero_force(rich_tire):
    f = rich_tire.forces([0.0, -100.0, 3000.0], 0.1, 0.1)
    assert f.fx[0] == 0 and f.fy[0] == 0 and f.my[0] == 0 and f.fx[1] == 0 and f.fy[1] == 0
    assert f.fx[2] != 0


def test_broadcasting_shapes(rich_tire):
    f = rich_tire.forces(np.full((3, 1), 3000.0), np.linspace(0, 0.2, 4), 0.0, vx=[[10.0]])
    assert f.fx.shape == f.fy.shape == f.my.shape == (3, 4)


def test_rolling_resistance_moment_hand_formula(rich_tire):
    c = rich_tire.coefficients
    fz, fx, vx = 3500.0, 800.0, 25.0
    v = vx / c["LONGVL"]
    expected = -c["UNLOADED_RADIUS"] * fz * (c["QSY1"] + c["QSY2"] * fx / c["FNOMIN"]
               + c["QSY3"] * abs(v) + c["QSY4"] * v**4) * c["LMY"]
    assert float(rich_tire.rolling_resistance_moment(fz, fx, vx)) == pytest.approx(expected, 1e-13)
    assert float(rich_tire.rolling_resistance_moment(fz, fx, -vx)) == pytest.approx(-expected)
    assert float(rich_tire.rolling_resistance_moment(fz, fx, 0.0)) == 0.0


def test_relaxation_lengths_hand_formula(rich_tire):
    c = rich_tire.coefficients
    fz = 3000.0
    fz0 = c["FNOMIN"]
    dfz = (fz - fz0 * c["LFZO"]) / (fz0 * c["LFZO"])
    sk = (
        fz
        * (c["PTX1"] + c["PTX2"] * dfz)
        * math.exp(-c["PTX3"] * dfz)
        * c["UNLOADED_RADIUS"]
        / fz0
        * c["LSGKP"]
    )
    sa = c["PTY1"] * math.sin(2 * math.atan(fz / (c["PTY2"] * fz0 * c["LFZO"]))) \
        * (1 - c["PKY3"] * abs(math.sin(0.02) * c["LGAY"])) * c["UNLOADED_RADIUS"] * c["LFZO"] \
        * c["LSGAL"]
    got = rich_tire.relaxation_lengths(fz, 0.02)
    assert float(got[0]) == pytest.approx(sk, rel=1e-13)
    assert float(got[1]) == pytest.approx(sa, rel=1e-13)


def test_effective_rolling_radius_hand_formula(rich_tire):
    c = rich_tire.coefficients
    fz, om = 3000.0, 80.0
    r_om = c["UNLOADED_RADIUS"] * (c["Q_RE0"] + c["Q_V1"] * (om * c["UNLOADED_RADIUS"]
                                                             / c["LONGVL"]) ** 2)
    re = r_om - c["FNOMIN"] / c["VERTICAL_STIFFNESS"] * (
        c["DREFF"] * math.atan(c["BREFF"] * fz / c["FNOMIN"]) + c["FREFF"] * fz / c["FNOMIN"]
    )
    assert float(rich_tire.effective_rolling_radius(fz, om)) == pytest.approx(re, rel=1e-13)
    # fallbacks: no ERR coefficients -> R - rho/3; no stiffness -> Q_FZ1 or 3 % R0 at FNOMIN
    bare = rich_tire.with_coefficients(DREFF=0.0, FREFF=0.0, Q_V1=0.0, Q_RE0=1.0)
    assert float(bare.effective_rolling_radius(fz, om)) == pytest.approx(
        0.30 - fz / 250000.0 / 3, rel=1e-13
    )
    nocz = bare.with_coefficients(VERTICAL_STIFFNESS=0.0)
    assert 0.29 < float(nocz.effective_rolling_radius(4000.0, 0.0)) == pytest.approx(0.297)


def test_with_scaling_rejects_unknown_name_and_bad_value(rich_tire):
    with pytest.raises(ConfigError, match="LMUZ"):
        rich_tire.with_scaling(LMUZ=0.6)
    with pytest.raises(ConfigError, match="LMUX.*>= 0"):
        rich_tire.with_scaling(LMUX=-1.0)
    with pytest.raises(ConfigError, match="LMUX"):
        rich_tire.with_scaling(LMUX="high")


def test_tire_is_immutable(rich_tire):
    with pytest.raises(AttributeError):
        rich_tire.name = "x"
    with pytest.raises(TypeError):
        rich_tire.coefficients["PCX1"] = 2.0  # type: ignore[index]
    with pytest.raises(ValueError):
        rich_tire.packed[0] = 1.0


def test_index_constants_match_names():
    for i, name in enumerate(C.NAMES):
        assert getattr(C, name) == i
    assert len(set(C.NAMES)) == len(C.NAMES)
    assert set(C.REQUIRED) == {"FNOMIN", "UNLOADED_RADIUS", "PCX1", "PDX1", "PKX1", "PCY1",
                               "PDY1", "PKY1"}
    for name in ("LFZO", "LCX", "LMUX", "LEX", "LKX", "LHX", "LVX", "LCY", "LMUY", "LEY", "LKY",
                 "LHY", "LVY", "LGAY", "LXAL", "LYKA", "LVYKA", "LS", "LMY"):
        assert name in C.SCALING_FACTORS


def test_packed_follows_names(rich_tire):
    for i, name in enumerate(C.NAMES):
        assert rich_tire.packed[i] == rich_tire.coefficients[name]
    assert isinstance(rich_tire, MagicFormula52)
    assert RICH["PCX1"] == rich_tire["PCX1"]


def test_road_friction_rule_is_one_function(rich_tire):
    # LMUX and LMUY times mu, nothing else: the tire method, the optimal slip and the vehicle
    # all use kernel.apply_road_friction
    from wheelslip.tire import kernel as K

    wet = rich_tire.on_road(0.6)
    diff = np.flatnonzero(wet.packed != rich_tire.packed)
    assert sorted(diff) == sorted([C.LMUX, C.LMUY])
    assert wet["LMUX"] == rich_tire["LMUX"] * 0.6 and wet["LMUY"] == rich_tire["LMUY"] * 0.6
    out = rich_tire.packed.copy()
    K.apply_road_friction.py_func(out, rich_tire.packed, 0.6)
    assert np.array_equal(out, wet.packed)
    a = optimal_slip(rich_tire, 3000.0, mu=0.6)
    b = optimal_slip(wet, 3000.0, mu=1.0)
    assert float(a.kappa_iso) == float(b.kappa_iso)
    with pytest.raises(ConfigError, match="road friction: expected a finite mu >= 0"):
        rich_tire.on_road(-0.1)
