"""MPC: model structure, batch == Riccati == generic QP, integral action, bad parameters."""

import numpy as np
import pytest
import scipy.optimize
import scipy.sparse
import scipy.sparse.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from wheelslip.control.mpc import (
    actuator_augmented_model,
    augmented_model,
    gain_batch,
    gain_riccati,
    plant_model,
    prediction_matrices,
    preview_gains,
    ramp_preview,
)
from wheelslip.errors import ControllerError

from .models import GEAR, INERTIA, MASS, RADIUS, TS, LinearAxle

ABC = augmented_model(TS, GEAR, INERTIA, RADIUS, MASS)


def test_augmented_model_is_the_appendix_delta_form():
    Ap, Bp, Bd, Cp = plant_model(TS, GEAR, INERTIA, RADIUS, MASS)
    A, B, C = ABC
    assert A.shape == (5, 5) and B.shape == (5, 1) and C.shape == (2, 5)
    np.testing.assert_array_equal(Ap, np.eye(3))
    np.testing.assert_allclose(Bp[:, 0], [TS * GEAR / (2 * INERTIA)] * 2 + [0.0])
    np.testing.assert_allclose(Bd[2], [TS / MASS, TS / MASS, 0.0])
    np.testing.assert_allclose(A[3:, :3], Cp)
    np.testing.assert_allclose(B[3:], Cp @ Bp)
    np.testing.assert_array_equal(C, np.hstack([np.zeros((2, 3)), np.eye(2)]))
    # simulate the plant and the delta form side by side: same outputs
    rng = np.random.default_rng(1)
    xp_prev = np.array([60.0, 61.0, 20.0])
    xp = xp_prev + Bp[:, 0] * 10.0 + Bd @ np.array([500.0, 400.0, 5.0])
    x = np.concatenate([xp - xp_prev, Cp @ xp])
    u = 10.0
    for _ in range(20):
        du = rng.normal(0, 20)
        u += du
        xp_prev, xp = xp, xp + Bp[:, 0] * u + Bd @ np.array([500.0, 400.0, 5.0])
        x = A @ x + B[:, 0] * du
        np.testing.assert_allclose(C @ x, Cp @ xp, rtol=1e-12)


def test_reference_state_is_an_equilibrium():
    A, B, C = ABC
    xr = np.array([0, 0, 0, 0.7, 0.9])
    np.testing.assert_allclose(A @ xr, xr)
    Phi, _ = prediction_matrices(A, B, C, 7)
    np.testing.assert_allclose(Phi @ xr, np.tile([0.7, 0.9], 7))


@pytest.mark.parametrize("N", [1, 2, 7, 60, 300])
@pytest.mark.parametrize("PQ", [(250.0, 250.0), (1.0, 1e4), ([[300.0, 20.0], [20.0, 100.0]], 5.0)])
def test_batch_equals_riccati(N, PQ):
    P, Q = PQ
    kb = gain_batch(*ABC, P, Q, 1.0, N)
    kr = gain_riccati(*ABC, P, Q, 1.0, N)
    assert kb.shape == kr.shape == (1, 5)
    assert np.max(np.abs(kb - kr)) <= 1e-8 * np.max(np.abs(kr))


def _rollout_residual(x0, xr, dU, P, Q, R, A, B, C):
    """Square-root residuals of the paper's cost, by forward simulation (no batch matrices)."""
    res = []
    x = x0.copy()
    sq_q, sq_p = np.linalg.cholesky(Q).T, np.linalg.cholesky(P).T
    N = len(dU)
    for i in range(N):
        x = A @ x + B[:, 0] * dU[i]
        e = C @ (x - xr)
        res.append((sq_p if i == N - 1 else sq_q) @ e)
        res.append([np.sqrt(R) * dU[i]])
    return np.concatenate(res)


def test_gain_is_the_minimiser_of_a_generic_least_squares_qp():
    """scipy.optimize.least_squares on the cost built by rollout gives du_0 = -K (x - x_r)."""
    A, B, C = ABC
    rng = np.random.default_rng(3)
    P, Q, R, N = 40.0 * np.eye(2), 12.0 * np.eye(2), 1.0, 25
    K = gain_riccati(A, B, C, P, Q, R, N)
    for _ in range(3):
        x0 = rng.normal(0, 1, 5) * [0.5, 0.5, 0.05, 1.0, 1.0]
        xr = np.array([0, 0, 0, *rng.uniform(0.5, 2.0, 2)])
        def fun(dU, x0=x0, xr=xr):
            return _rollout_residual(x0, xr, dU, P, Q, R, A, B, C)

        # the residual is affine in dU: its Jacobian by unit perturbations of the rollout is exact
        f0 = fun(np.zeros(N))
        jac = np.column_stack([fun(e) - f0 for e in np.eye(N)])
        sol = scipy.optimize.least_squares(
            fun, np.zeros(N), jac=lambda _dU, jac=jac: jac, xtol=1e-15, ftol=1e-15, gtol=1e-15,
            method="trf",
        )
        du0 = -(K @ (x0 - xr))[0]
        assert sol.x[0] == pytest.approx(du0, rel=1e-7, abs=1e-9)


def _kkt_gain(A, B, C, P, Q, R, N):
    """Gain from the sparse KKT system of the simultaneous QP (states and inputs as variables)."""
    nx = A.shape[0]
    nz = N * (nx + 1)  # [du_0..du_{N-1}, x_1..x_N]
    H = scipy.sparse.lil_matrix((nz, nz))
    for i in range(N):
        H[i, i] = R
        W = P if i == N - 1 else Q
        blk = C.T @ W @ C
        o = N + i * nx
        H[o : o + nx, o : o + nx] = blk
    Aeq = scipy.sparse.lil_matrix((N * nx, nz))
    for i in range(N):
        r = i * nx
        Aeq[r : r + nx, N + i * nx : N + (i + 1) * nx] = np.eye(nx)
        Aeq[r : r + nx, i] = -B
        if i > 0:
            Aeq[r : r + nx, N + (i - 1) * nx : N + i * nx] = -A
    kkt = scipy.sparse.bmat([[H, Aeq.T], [Aeq, None]], format="csc")
    lu = scipy.sparse.linalg.splu(kkt)
    K = np.empty(nx)
    for j in range(nx):
        rhs = np.zeros(nz + N * nx)
        rhs[nz : nz + nx] = A[:, j]  # x_1 - B du_0 = A x_0 with x_0 = e_j
        K[j] = -lu.solve(rhs)[0]
    return K[None, :]


@pytest.mark.parametrize("N", [10, 300])
def test_riccati_equals_sparse_kkt_qp(N):
    P, Q = 250.0 * np.eye(2), 250.0 * np.eye(2)
    kk = _kkt_gain(*ABC, P, Q, 1.0, N)
    kr = gain_riccati(*ABC, P, Q, 1.0, N)
    assert np.max(np.abs(kk - kr)) <= 1e-8 * np.max(np.abs(kr))


def test_riccati_equals_qr_least_squares_at_paper_horizon():
    """N = 1450: the batch normal equations lose digits (cond(G) ~ 4e9); a QR least-squares solve
    of the same stacked problem ``min ||[Omega^1/2 (Phi x + Gamma dU); Psi^1/2 dU]||`` does not."""
    A, B, C = ABC
    N = 1450
    Phi, Gamma = prediction_matrices(A, B, C, N)
    w = np.sqrt(250.0)
    M = np.vstack([w * Gamma, np.eye(N)])
    rhs = np.vstack([w * Phi, np.zeros((N, 5))])
    k_qr = np.linalg.lstsq(M, rhs, rcond=None)[0][:1]
    kr = gain_riccati(A, B, C, 250.0, 250.0, 1.0, N)
    assert np.max(np.abs(k_qr - kr)) <= 1e-8 * np.max(np.abs(kr))
    kb = gain_batch(A, B, C, 250.0, 250.0, 1.0, N)  # paper's formula: close, but not to 1e-8
    assert np.max(np.abs(kb - kr)) <= 1e-6 * np.max(np.abs(kr))


def _closed_loop(K, d, r=1.2, steps=3000):
    """Linear axle + MPC (delta form, measured dx_p) with a constant disturbance."""
    plant = LinearAxle(d=d)
    prev = plant.x.copy()
    u = 0.0
    for _ in range(steps):
        x = np.concatenate([plant.x - prev, plant.y - r])
        u -= float(K[0] @ x)
        prev = plant.x.copy()
        plant.step(u)
    return plant.y, u


def test_integral_action_zero_steady_state_error_against_constant_disturbance():
    K = gain_riccati(*ABC, 250.0, 250.0, 1.0, 1450)
    y, _ = _closed_loop(K, d=(1500.0, 1500.0, 0.0))
    np.testing.assert_allclose(y, 1.2, atol=1e-9)
    # unequal tire forces + clutch torque: the single input cannot zero both errors; their mean
    # (the only controllable direction, with P = Q scalar) is still exactly the reference
    y, _ = _closed_loop(K, d=(1500.0, 1300.0, 40.0))
    assert np.mean(y) == pytest.approx(1.2, abs=1e-9)


@settings(max_examples=30, deadline=None)
@given(
    P=st.floats(0.1, 1e4),
    Q=st.floats(0.1, 1e4),
    N=st.integers(1, 400),
    F=st.floats(-3000.0, 3000.0),
    r=st.floats(-2.0, 2.0),
)
def test_random_weights_give_finite_gains_and_zero_steady_state_error(P, Q, N, F, r):
    """Plant = prediction model + constant disturbance, so in delta coordinates the closed loop is
    exactly ``x~(k+1) = (A - B K) x~(k)``; its limit (matrix power, 2^26 steps: some weight
    combinations converge over ~1e5 samples) must have zero tracking error."""
    A, B, C = ABC
    K = gain_riccati(A, B, C, P, Q, 1.0, N)
    assert np.all(np.isfinite(K))
    Acl = A - B @ K
    # uncontrollable modes (dv_x, d(omega_L - omega_R)) sit at 1 (defective: ~sqrt(eps) jitter)
    assert max(abs(np.linalg.eigvals(Acl))) <= 1.0 + 1e-6
    plant = LinearAxle(d=(F, F, 0.0))
    x_prev = plant.x.copy()
    plant.step(0.0)
    x0 = np.concatenate([plant.x - x_prev, plant.y - r])
    # equal forces keep the loop on the symmetric subspace x = T z, z = (d omega, d v_x, y); off it
    # the wheel-speed difference is uncontrollable with one input (a Jordan block at 1)
    T = np.array([[1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1]], dtype=float)
    Acl_r = np.linalg.pinv(T) @ Acl @ T
    np.testing.assert_allclose(Acl @ T, T @ Acl_r, atol=1e-12)
    z_inf = np.linalg.matrix_power(Acl_r, 2**26) @ x0[[0, 2, 3]]
    assert np.all(np.isfinite(z_inf))
    assert abs(z_inf[2]) <= 1e-9 * (1.0 + abs(x0[2]) + abs(x0[3]))
    # and the first samples of the real plant loop follow the same recursion
    y, _ = _closed_loop(K, d=(F, F, 0.0), r=r, steps=50)
    assert np.all(np.isfinite(y))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"N": 0}, "N"),
        ({"N": 2.5}, "N"),
        ({"P": -1.0}, "P"),
        ({"Q": -0.1}, "Q"),
        ({"R": 0.0}, "R"),
        ({"R": -1.0}, "R"),
        ({"Q": [[1.0, 2.0], [2.0, 1.0]]}, "Q"),  # indefinite
        ({"P": [[1.0, 0.5], [0.0, 1.0]]}, "P"),  # not symmetric
        ({"P": np.eye(3)}, "P"),
        ({"Q": float("nan")}, "Q"),
    ],
)
@pytest.mark.parametrize("fn", [gain_batch, gain_riccati])
def test_bad_parameters_raise(fn, kwargs, match):
    args = {"P": 1.0, "Q": 1.0, "R": 1.0, "N": 5} | kwargs
    with pytest.raises(ControllerError, match=match):
        fn(*ABC, **args)


@pytest.mark.parametrize("name", ["Ts", "gear_ratio", "wheel_inertia", "wheel_radius", "mass"])
def test_bad_model_parameters_raise(name):
    args = {"Ts": TS, "gear_ratio": GEAR, "wheel_inertia": INERTIA, "wheel_radius": RADIUS,
            "mass": MASS} | {name: -1.0}
    with pytest.raises(ControllerError, match=name):
        augmented_model(**args)


def _ramp_qp_first_move(A, B, C, P, Q, R, N, x0, r0, dr, m):
    """First move of the QP with the reference ramping from ``r0`` by ``dr`` over ``m`` samples
    (then held), both outputs, by rollout least squares (no Riccati, no batch matrices)."""
    sq_q, sq_p = np.sqrt(Q), np.sqrt(P)

    def fun(dU):
        res, x = [], x0.copy()
        for i in range(N):
            x = A @ x + B[:, 0] * dU[i]
            r = r0 + dr * min(i + 1, m) / m
            res.append((sq_p if i == N - 1 else sq_q) * (C @ x - r))
            res.append([np.sqrt(R) * dU[i]])
        return np.concatenate(res)

    f0 = fun(np.zeros(N))
    jac = np.column_stack([fun(e) - f0 for e in np.eye(N)])
    return np.linalg.lstsq(jac, -f0, rcond=None)[0][0]


@pytest.mark.parametrize("delay", [0, 3])
def test_ramp_preview_is_the_first_move_of_the_ramping_reference_qp(delay):
    """du_0 = -K (x - x_r(r_0)) + W_m (r_target - r_0) equals the QP with the ramp in its cost,
    for ramps shorter and longer than the horizon, with and without the actuator path."""
    A, B, C = ABC
    if delay:
        A, B, C = actuator_augmented_model(A, B, C, delay, 0.5)
    P, Q, R, N = 40.0, 12.0, 1.0, 30
    K = gain_riccati(A, B, C, P, Q, R, N)
    kp = preview_gains(A, B, C, P, Q, R, N, M=N)
    W = ramp_preview(kp, K[0, 3] + K[0, 4])
    rng = np.random.default_rng(5)
    x0 = np.zeros(A.shape[0])
    x0[:5] = rng.normal(0, 1, 5) * [0.5, 0.5, 0.05, 1.0, 1.0]
    r0, dr = 0.4, 1.1
    xr = np.zeros(A.shape[0])
    xr[3:5] = r0
    for m in (1, 4, 11, N):
        want = _ramp_qp_first_move(A, B, C, P, Q, R, N, x0, r0, dr, m)
        got = -(K @ (x0 - xr))[0] + W[m - 1] * dr
        assert got == pytest.approx(want, rel=1e-7, abs=1e-9)


def test_preview_gains_sum_to_the_held_reference_gain():
    """A reference held over the whole horizon is the plain law's x_r: sum_i kp_i = k3 + k4."""
    A, B, C = actuator_augmented_model(*ABC, 2, 0.3)
    K = gain_riccati(A, B, C, 250.0, 250.0, 1.0, 400)
    kp = preview_gains(A, B, C, 250.0, 250.0, 1.0, 400, M=400)
    assert kp.sum() == pytest.approx(K[0, 3] + K[0, 4], rel=1e-9)
    # with the table cut at 32 samples, W_m for m <= 32 is the same
    short = ramp_preview(preview_gains(A, B, C, 250.0, 250.0, 1.0, 400), K[0, 3] + K[0, 4])
    full = ramp_preview(kp, K[0, 3] + K[0, 4])
    np.testing.assert_allclose(short, full[:32], rtol=1e-12)
