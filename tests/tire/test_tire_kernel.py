"""Numba kernel: equal to the numpy reference; transient slip; low-speed damping; default tire."""

from __future__ import annotations

import math
import tomllib
import warnings
from importlib import resources

import numpy as np
import pytest
from test_tire_equations import _hand_mf52
from tire_cases import RICH_SCALING, make_tire

from wheelslip.slip import iso_to_driving
from wheelslip.tire import kernel as K
from wheelslip.tire import load, load_default, optimal_slip


def _tires():
    out = [make_tire(**RICH_SCALING), make_tire(), load_default().with_scaling(LMUX=0.6, LMUY=0.6)]
    return out


def _grid(n=4000, seed=0):
    rng = np.random.default_rng(seed)
    return (
        rng.uniform(-500.0, 9000.0, n),  # includes fz <= 0
        rng.uniform(-1.0, 1.0, n) ** 3,
        rng.uniform(-0.6, 0.6, n),
        rng.uniform(-0.1, 0.1, n),
        np.concatenate([rng.uniform(-2.0, 2.0, n // 4), rng.uniform(0.5, 80.0, n - n // 4)]),
    )


def _check_close(a, b, scale):
    # relative 1e-12 of the value, with a floor of 1e-12 of the force scale (near zero crossings)
    assert np.all(np.abs(a - b) <= 1e-12 * np.maximum(np.abs(b), scale)), np.max(np.abs(a - b))


@pytest.mark.parametrize("which", range(3))
def test_forces_wrapper_equals_scalar_array_and_parallel_kernels(which):
    # forces() is a thin wrapper over the array loop; the scalar and parallel entry points give
    # the same bits (the equations' independent check is the hand oracle below and in
    # test_tire_equations.py)
    tire = _tires()[which]
    fz, k, a, g, vx = _grid(seed=which)
    ref = tire.forces(fz, k, a, g, vx)
    ox, oy = np.empty_like(fz), np.empty_like(fz)
    K.combined_forces_array(tire.packed, fz, k, a, g, vx, ox, oy)
    assert np.array_equal(ox, ref.fx) and np.array_equal(oy, ref.fy)
    for i in range(0, len(fz), 97):
        fx, fy = K.combined_forces(tire.packed, fz[i], k[i], a[i], g[i], vx[i])
        assert fx == ox[i] and fy == oy[i]
        my = K.rolling_resistance_moment(tire.packed, fz[i], fx, vx[i])
        assert my == float(ref.my[i])
    px = np.empty_like(fz)
    py = np.empty_like(fz)
    K.combined_forces_array_parallel(tire.packed, fz, k, a, g, vx, px, py)
    assert np.array_equal(px, ox) and np.array_equal(py, oy)


def _array_tire(which, shared_tires):
    """MF 5.2 (rich scaling, the default slick) or MF 6.1 / 6.2 (the shared sample at 15 % over
    nominal pressure)."""
    if which == "mf52":
        return make_tire(**RICH_SCALING)
    if which == "default":
        return load_default()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mf6 = load(shared_tires / "MagicFormula61_Paramerters.tir")
    return mf6.with_coefficients(FITTYP=62 if which == "mf62" else 61,
                                 INFLPRES=1.15 * mf6["NOMPRES"])


@pytest.mark.parametrize("which", ["mf52", "default", "mf61", "mf62"])
def test_array_methods_equal_scalar_kernel_at_every_point(which, shared_tires):
    # every vectorised method is one compiled loop over the points; each point must carry the
    # bits of the scalar kernel function called with that point's numbers
    tire = _array_tire(which, shared_tires)
    p = tire.packed
    fz, k, a, g, vx = _grid(n=600, seed=7)
    omega = vx / 0.3 + 3.0
    f = tire.forces(fz, k, a, g, vx)
    fx0, fy0 = tire.fx_pure(fz, k, g, vx), tire.fy_pure(fz, a, g, vx)
    mux, muy = tire.peak_friction(fz, g)
    kx, ky = tire.slip_stiffness(fz), tire.cornering_stiffness(fz, g)
    sk, sa = tire.relaxation_lengths(fz, g)
    re = tire.effective_rolling_radius(fz, omega)
    my = tire.rolling_resistance_moment(fz, 3.0 * fx0, vx, g)
    for i in range(fz.size):
        fxi, fyi = K.combined_forces(p, fz[i], k[i], a[i], g[i], vx[i])
        assert (f.fx[i], f.fy[i]) == (fxi, fyi), i
        assert f.my[i] == K.rolling_resistance_moment(p, fz[i], fxi, vx[i], g[i]), i
        assert fx0[i] == K.combined_forces(p, fz[i], k[i], 0.0, g[i], vx[i])[0], i
        assert fy0[i] == K.combined_forces(p, fz[i], 0.0, a[i], g[i], vx[i])[1], i
        assert (mux[i], muy[i]) == K.peak_friction(p, fz[i], g[i]), i
        assert kx[i] == K.slip_stiffnesses(p, fz[i], 0.0)[0], i
        assert ky[i] == K.slip_stiffnesses(p, fz[i], g[i])[1], i
        assert (sk[i], sa[i]) == K.relaxation_lengths(p, fz[i], g[i]), i
        assert re[i] == K.effective_rolling_radius(p, fz[i], omega[i]), i
        assert my[i] == K.rolling_resistance_moment(p, fz[i], 3.0 * fx0[i], vx[i], g[i]), i


def test_array_methods_broadcast_and_keep_shapes(rich_tire):
    f = rich_tire.forces(np.array([[2000.0], [4000.0]]), [0.0, 0.05, -0.1], 0.02)
    assert f.fx.shape == f.fy.shape == f.my.shape == (2, 3)
    assert rich_tire.fx_pure(3000.0, 0.05).shape == ()
    assert rich_tire.peak_friction([1000.0, 2000.0])[0].shape == (2,)
    assert rich_tire.effective_rolling_radius(np.full((2, 2), 3000.0), 60.0).shape == (2, 2)
    assert rich_tire.forces([], [], []).my.shape == (0,)
    with pytest.raises(ValueError, match="broadcast"):
        rich_tire.relaxation_lengths([1000.0, 2000.0], [0.0, 0.1, 0.2])


def test_shared_file_forces_equal_hand_written_equations(shared_tires):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tire = load(shared_tires / "MagicFormula52_Paramerters.tir")
    c = dict(tire.coefficients)
    rng = np.random.default_rng(7)
    for _ in range(200):  # above VXLOW (the oracle has no low-speed reduction), vx > 0
        fz, kap = rng.uniform(500.0, 8000.0), rng.uniform(-0.3, 0.3)
        alpha, gam = rng.uniform(-0.2, 0.2), rng.uniform(-0.1, 0.1)
        _, _, fx, fy = _hand_mf52(c, fz, kap, alpha, gam)
        got = tire.forces(fz, kap, alpha, gam, 20.0)
        _check_close(np.array([float(got.fx)]), np.array([fx]), 1e-3 * fz)
        _check_close(np.array([float(got.fy)]), np.array([fy]), 1e-3 * fz)


def test_stiffnesses_by_hand_and_as_slopes_of_the_force_curves(rich_tire):
    p = rich_tire.packed
    c = rich_tire.coefficients
    for fz in (-10.0, 50.0, 2500.0, 7000.0):
        for gam in (0.0, 0.05):
            sk, sa = K.relaxation_lengths(p, fz, gam)
            assert sk > 0 and sa > 0
    fz = 3000.0
    dfz = (fz - c["FNOMIN"] * c["LFZO"]) / (c["FNOMIN"] * c["LFZO"])
    kx_hand = fz * (c["PKX1"] + c["PKX2"] * dfz) * math.exp(c["PKX3"] * dfz) * c["LKX"]
    kx, _ = K.slip_stiffnesses(p, fz, 0.0)
    assert kx == pytest.approx(kx_hand, rel=1e-13)
    assert float(rich_tire.slip_stiffness(fz)) == kx
    # the stiffnesses are the slopes of the force curves at the origin (symmetric part)
    h = 1e-7
    t = rich_tire.with_coefficients(PHX1=0.0, PHX2=0.0, PVX1=0.0, PVX2=0.0, PHY1=0, PHY2=0,
                                    PVY1=0, PVY2=0)
    dfx = (t.fx_pure(fz, h) - t.fx_pure(fz, -h)) / (2 * h)
    assert float(dfx) == pytest.approx(float(t.slip_stiffness(fz)), rel=1e-6)
    dfy = (t.fy_pure(fz, h) - t.fy_pure(fz, -h)) / (2 * h)
    assert float(dfy) == pytest.approx(float(t.cornering_stiffness(fz)), rel=1e-6)


def test_transient_slip_converges_with_time_constant():
    tire = load_default()
    p = tire.packed
    fz, vx = 3300.0, 12.0
    vsx = -0.6  # wheel faster than the road: steady kappa = -vsx/|vx| = 0.05
    sk, _ = K.relaxation_lengths(p, fz, 0.0)
    tau = sk / abs(vx)
    dt = tau / 200.0
    kap = 0.0
    ts = np.arange(1, 1001) * dt
    got = []
    for _ in ts:  # RK4 of the scalar ODE

        def f(k):
            return K.transient_slip_rates(p, fz, 0.0, k, 0.0, vsx, 0.0, vx)[0]

        k1 = f(kap)
        k2 = f(kap + 0.5 * dt * k1)
        k3 = f(kap + 0.5 * dt * k2)
        k4 = f(kap + dt * k3)
        kap += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        got.append(kap)
    expected = 0.05 * (1.0 - np.exp(-ts / tau))
    assert np.max(np.abs(np.array(got) - expected)) < 1e-9
    assert got[-1] == pytest.approx(0.05, rel=1e-2)
    # lateral: steady alpha' = vsy/|vx| = tan(alpha) with the same first-order law
    _, da = K.transient_slip_rates(p, fz, 0.0, 0.0, 0.0, 0.0, 0.3, vx)
    _, sa = K.relaxation_lengths(p, fz, 0.0)
    assert da == pytest.approx(0.3 / sa)
    # at standstill the rate is finite: sigma d(kappa')/dt = -vsx
    dk, _ = K.transient_slip_rates(p, fz, 0.0, 0.02, 0.0, -0.1, 0.0, 0.0)
    assert dk == pytest.approx(0.1 / sk)


def test_low_speed_forces_equal_combined_above_vxlow(rich_tire):
    p = rich_tire.packed
    rng = np.random.default_rng(3)
    for _ in range(200):
        fz, k, at, g = rng.uniform(500, 8000), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), 0.02
        vx = rng.uniform(1.0, 50.0)  # VXLOW = 1
        fl = K.low_speed_forces(p, fz, k, at, g, vx, rng.normal(), rng.normal())
        fc = K.combined_forces(p, fz, k, math.atan(at), g, vx)
        assert fl[0] == pytest.approx(fc[0], rel=1e-12, abs=1e-9)
        assert fl[1] == pytest.approx(fc[1], rel=1e-12, abs=1e-9)


def test_low_speed_damping_opposes_slip_speed_and_fades():
    p = load_default().packed
    fz = 3300.0
    # standstill, zero transient slip: force = damping only, opposing the slip speed
    fx, fy = K.low_speed_forces(p, fz, 0.0, 0.0, 0.0, 0.0, 0.01, 0.01)
    assert fx == pytest.approx(-3000.0 * 0.01, rel=1e-3) and fy == pytest.approx(-30.0, rel=1e-2)
    # and no force at all from a wheel at rest (shifts are faded out too)
    assert K.low_speed_forces(p, fz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) == (0.0, 0.0)
    ks = [K.low_speed_damping(p, v) for v in np.linspace(0.0, 1.2, 13)]
    assert ks[0] == 3000.0 and ks[-1] == 0.0 and ks[-3] == 0.0
    assert np.all(np.diff(ks) <= 0)


def _spin_mode(kvlow0: float, t_end: float = 1.0) -> np.ndarray:
    """Wheel spin DOF on a standing car: J domega/dt = -Re Fx, with the transient slip."""
    tire = load_default().with_coefficients(KVLOW0=kvlow0)
    p = tire.packed
    fz, j, re = 3300.0, 1.1, 0.32
    x = np.array([2.0, 0.0])  # omega (rad/s) kick, kappa'

    def rhs(x):
        om, kap = x
        vsx = -om * re
        dk, _ = K.transient_slip_rates(p, fz, 0.0, kap, 0.0, vsx, 0.0, 0.0)
        fx, _ = K.low_speed_forces(p, fz, kap, 0.0, 0.0, 0.0, vsx, 0.0)
        return np.array([-re * fx / j, dk])

    dt = 2e-5
    out = []
    for _ in range(int(t_end / dt)):
        k1 = rhs(x)
        k2 = rhs(x + 0.5 * dt * k1)
        k3 = rhs(x + 0.5 * dt * k2)
        k4 = rhs(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x[0])
    return np.array(out)


def test_standing_wheel_does_not_oscillate_with_low_speed_damping():
    undamped = _spin_mode(0.0, 0.3)
    damped = _spin_mode(3000.0, 0.3)
    n = len(undamped)
    assert np.max(np.abs(undamped[-n // 3 :])) > 1.0  # the bare relaxation model rings on
    assert np.max(np.abs(damped[-n // 3 :])) < 0.01 * 2.0  # MF-Tyre damping: gone in < 0.2 s


def test_rolling_resistance_sign():
    p = load_default().packed
    assert K.rolling_resistance_moment(p, 3000.0, 0.0, 20.0) < 0.0
    assert K.rolling_resistance_moment(p, 3000.0, 0.0, -20.0) > 0.0
    assert K.rolling_resistance_moment(p, 3000.0, 0.0, 0.0) == 0.0
    assert K.rolling_resistance_moment(p, 0.0, 0.0, 20.0) == 0.0


def _rear_static_load() -> float:
    """Rear static wheel load (N) of the vehicle engineer's default car, from its TOML."""
    data = resources.files("wheelslip").joinpath("data/default_car.toml").read_text()
    body = tomllib.loads(data)["body"]
    return body["mass"] * 9.80665 * body["cg_to_front"] / body["wheelbase"] / 2.0


def test_default_tire_peak_slip_is_4_4_percent_at_mu_0_6():
    tire = load_default()
    fz = _rear_static_load()
    assert 2800.0 < fz < 3800.0
    opt = optimal_slip(tire.with_scaling(LMUX=0.6, LMUY=0.6), fz)
    s = float(iso_to_driving(opt.kappa_iso))
    assert s == pytest.approx(float(opt.kappa_paper))
    assert abs(s - 0.044) <= 0.001
    # mu passed to optimal_slip is the same as scaling the tire
    assert float(optimal_slip(tire, fz, mu=0.6).kappa_paper) == pytest.approx(s, rel=1e-9)


def test_optimal_slip_vectorised_and_combined():
    tire = load_default()
    fz = np.array([2000.0, 3300.0, 5000.0])
    mu = np.array([[1.0], [0.6], [0.4]])
    opt = optimal_slip(tire, fz, mu=mu)
    assert opt.kappa_iso.shape == (3, 3)
    assert np.all(np.diff(opt.kappa_iso, axis=0) < 0)  # lower mu, smaller peak slip
    for i in range(3):
        for j in range(3):
            t = tire.with_scaling(LMUX=float(mu[i, 0]), LMUY=float(mu[i, 0]))
            ks = np.linspace(0, 0.3, 30001)
            fx = t.forces(fz[j], ks, 0.0).fx
            assert opt.fx_peak[i, j] >= fx.max() - 1e-9
            assert abs(opt.kappa_iso[i, j] - ks[np.argmax(fx)]) < 2e-5
    with_alpha = optimal_slip(tire, 3300.0, mu=0.6, alpha=0.08)
    assert float(with_alpha.fx_peak) < float(optimal_slip(tire, 3300.0, mu=0.6).fx_peak)


@pytest.mark.parametrize("which", range(3))
def test_numpy_yardstick_of_the_bench_equals_the_kernel(which):
    # the bench's plain-numpy MF 5.2 (book forms, numpy's libm) is the same model: the ratio
    # tire_api_vs_numpy compares like with like (and it is one more independent formulation)
    from wheelslip import bench

    tire = _tires()[which]
    fz, k, a, g, vx = _grid(n=20_000, seed=11 + which)
    fz = np.abs(fz) + 100.0
    vx = np.where(np.abs(vx) < 2.0, 2.0, vx)  # above VXLOW: no low-speed reduction
    f = tire.forces(fz, k, a, g, vx)
    fx, fy, my = bench.numpy_mf52_forces(tire.coefficients, fz, k, a, g, vx)
    _check_close(fx, f.fx, 1000.0)  # libm against the kernel's own elementary functions (1 ulp)
    _check_close(fy, f.fy, 1000.0)
    _check_close(my, f.my, 10.0)


def test_bench_tire_api_figures_run():
    from wheelslip import bench

    assert bench.tire_api_evals_per_s(n=2000) > 0.0
    assert bench.tire_numpy_evals_per_s(n=2000) > 0.0


@pytest.mark.slow
def test_bench_tire_api_against_numpy_in_one_run():
    # the bar on an idle machine: >= 5 M points/s and >= 3x the numpy formulation
    from wheelslip import bench

    fig = bench._tire_api_figures()
    print(fig)
    assert fig["tire_api_vs_numpy"] == round(
        fig["tire_api_evals_per_s"] / fig["tire_numpy_evals_per_s"], 2)
    assert fig["tire_api_vs_numpy"] >= 3.0


@pytest.mark.parametrize("version", ["5.2", "6.1"])
def test_batch_rows_equal_the_array_loop_per_tire(version, shared_tires):
    # k tires of one version on the same points: row r is combined_forces_array of tire r
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        base = (load_default() if version == "5.2"
                else load(shared_tires / "MagicFormula61_Paramerters.tir")).packed
    rng = np.random.default_rng(7)
    ps = np.repeat(base[None, :], 5, axis=0)
    for row, scale in zip(ps[1:], (0.9, 1.1, 0.95, 1.05), strict=True):
        row[[K.PDX1, K.PDY1]] *= scale
    n = 300
    fz, kap = rng.uniform(500, 8000, n), rng.uniform(-0.4, 0.4, n)
    alp, gam, vx = rng.uniform(-0.3, 0.3, n), rng.uniform(-0.05, 0.05, n), np.full(n, 15.0)
    bx, by = np.empty((5, n)), np.empty((5, n))
    K.combined_forces_batch(ps, fz, kap, alp, gam, vx, bx, by)
    for r in range(5):
        ox, oy = np.empty(n), np.empty(n)
        K.combined_forces_array(ps[r].copy(), fz, kap, alp, gam, vx, ox, oy)
        assert np.array_equal(bx[r], ox) and np.array_equal(by[r], oy), r
    assert not np.array_equal(bx[0], bx[1])  # the rows are different tires
