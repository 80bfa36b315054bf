"""Unconstrained MPC with integral action for the rear-wheel slip velocities (paper section 'MPC'
and appendix).

Prediction model (forward Euler, sample time ``Ts``), states ``x_p = (omega_L, omega_R, v_x)``::

    x_p(k+1) = A_p x_p(k) + B_p u(k) + B_d d(k),   y(k) = C_p x_p(k)
    A_p = I_3,  B_p = [Ts g/(2 I), Ts g/(2 I), 0]^T,
    B_d = [[-Ts r/I, 0, Ts/I], [0, -Ts r/I, -Ts/I], [Ts/m, Ts/m, 0]],  d = (F_xL, F_xR, T_c)
    C_p = [[r, 0, -1], [0, r, -1]]                     (outputs: slip velocities omega r - v_x)

Delta form (appendix), state ``x = [dx_p; y]`` with ``dx_p(k) = x_p(k) - x_p(k-1)``::

    A = [[A_p, 0], [C_p A_p, I_2]],  B = [[B_p], [C_p B_p]],  C = [0_{2x3}, I_2]

The unmeasured disturbance d is taken constant, so it drops out of the delta form; ``dx_p`` of the
last step carries it, which is the integral action. Cost (paper eq. cost1)::

    J = sum_{i=0}^{N-1} (y_i - r)' Q (y_i - r) + du_i' R du_i  +  (y_N - r)' P (y_N - r)

Batch solution (appendix): ``Y = Phi x + Gamma dU``, ``Omega = blkdiag(Q, ..., Q, P)``,
``Psi = R I``, ``G = 2 (Psi + Gamma' Omega Gamma)``, ``F = 2 Gamma' Omega``,
``dU* = -G^{-1} (F Phi x - F Re)``, ``u(k) = u(k-1) + dU*_0``. For a reference held over the
horizon ``Re = Phi x_r`` with ``x_r = [0, 0, 0, r_L, r_R]`` (an equilibrium of the delta model with
``du = 0``), so ``du = -K (x - x_r)`` with ``K = e_1' G^{-1} F Phi`` (1 x 5).
:func:`gain_riccati` solves the same finite-horizon problem by the backward Riccati recursion in
O(N); the controller uses it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import ClassVar

import numpy as np

from ..errors import ControllerError
from ..rules import check_weight
from ..slip import slip_velocity_scalar
from .params import param

NX, NY = 5, 2
MAX_DELAY = 8  #: largest actuator + measurement delay the prediction model holds (samples)
MAX_PREVIEW = 32  #: samples of a reference ramp the MPC previews exactly (longer: the same)
TINY = 1e-12  #: decayed filter states below this are flushed to 0 (N m, rad)


def _positive(name: str, value: float) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0.0:
        raise ControllerError(f"{name}: expected a finite value > 0, got {value!r}")
    return v


def plant_model(
    Ts: float, gear_ratio: float, wheel_inertia: float, wheel_radius: float, mass: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The paper's prediction model ``(A_p, B_p, B_d, C_p)`` (eq. MPC_int_State_space).

    Parameters are the sample time (s), gear ratio (-), rear wheel + reflected driveline inertia
    (kg m^2), wheel radius (m) and vehicle mass (kg). Shapes (3,3), (3,1), (3,3), (2,3).
    """
    Ts = _positive("Ts", Ts)
    g = _positive("gear_ratio", gear_ratio)
    inertia = _positive("wheel_inertia", wheel_inertia)
    r = _positive("wheel_radius", wheel_radius)
    m = _positive("mass", mass)
    Ap = np.eye(3)
    Bp = np.array([[Ts * g / (2 * inertia)], [Ts * g / (2 * inertia)], [0.0]])
    Bd = np.array(
        [
            [-Ts * r / inertia, 0.0, Ts / inertia],
            [0.0, -Ts * r / inertia, -Ts / inertia],
            [Ts / m, Ts / m, 0.0],
        ]
    )
    Cp = np.array([[r, 0.0, -1.0], [0.0, r, -1.0]])
    return Ap, Bp, Bd, Cp


def augmented_model(
    Ts: float, gear_ratio: float, wheel_inertia: float, wheel_radius: float, mass: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Delta-u model of the appendix ``(A, B, C)``, state ``[dx_p; y]``, 5 states."""
    Ap, Bp, _, Cp = plant_model(Ts, gear_ratio, wheel_inertia, wheel_radius, mass)
    A = np.block([[Ap, np.zeros((3, 2))], [Cp @ Ap, np.eye(2)]])
    B = np.vstack([Bp, Cp @ Bp])
    C = np.hstack([np.zeros((2, 3)), np.eye(2)])
    return A, B, C


def actuator_samples(delay: float, time_constant: float, Ts: float) -> tuple[int, float]:
    """``(d, a)``: the delay (s) as ``d`` whole samples, the lag (s) plus the fraction of a
    sample left over as the pole ``a = exp(-Ts / tau)`` of a first-order lag (0 without lag)."""
    if not (np.isfinite(delay) and delay >= 0.0 and np.isfinite(time_constant)
            and time_constant >= 0.0):
        raise ControllerError(
            f"actuator delay/lag: expected finite values >= 0 s, got {delay}, {time_constant}"
        )
    d = int(np.floor(delay / Ts + 1e-9))
    if d > MAX_DELAY:
        raise ControllerError(
            f"actuator + measurement delay: expected at most {MAX_DELAY} samples "
            f"({MAX_DELAY * Ts} s), got {delay} s"
        )
    tau = time_constant + max(0.0, delay - d * Ts)
    return d, (float(np.exp(-Ts / tau)) if tau > 0.0 else 0.0)


def actuator_augmented_model(A, B, C, d: int, a: float) -> tuple[np.ndarray, ...]:
    """The delta model with the actuator path: the torque reaching the wheels lags the command by
    ``d`` samples and then a first-order lag with pole ``a``.

    State ``[dx_p; y; dT; z_1..z_d]`` (n = 6 + d): ``dT`` the increment of the torque at the
    wheels, ``z_j = du(k - j)`` the commanded increments still in the delay line::

        dx_p+ = A_p dx_p + B_p dT,    y+ = y + C_p (A_p dx_p + B_p dT)
        dT+   = a dT + (1 - a) (z_d if d > 0 else du),   z_1+ = du,  z_j+ = z_(j-1)
    """
    n0 = A.shape[0]  # 5: [dx_p; y]
    n = n0 + 1 + d
    Aa = np.zeros((n, n))
    Ba = np.zeros((n, 1))
    Aa[:n0, :n0] = A
    Aa[:n0, n0] = B[:, 0]  # the torque increment drives dx_p and y as du did
    Aa[n0, n0] = a
    if d > 0:
        Aa[n0, n0 + d] = 1.0 - a
        Ba[n0 + 1, 0] = 1.0
        for j in range(1, d):
            Aa[n0 + 1 + j, n0 + j] = 1.0
    else:
        Ba[n0, 0] = 1.0 - a
    Ca = np.hstack([C, np.zeros((C.shape[0], 1 + d))])
    return Aa, Ba, Ca


def _weight(name: str, w: object, ny: int, *, strict: bool = False) -> np.ndarray:
    """``w`` as an ``ny x ny`` weight matrix (:func:`wheelslip.rules.check_weight`)."""
    try:
        return check_weight(name, w, strict=strict, size=ny)
    except ValueError as err:
        raise ControllerError(str(err)) from None


def _check(A, B, C, P, Q, R, N):
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    nx = A.shape[0]
    if A.shape != (nx, nx) or B.shape != (nx, 1) or C.ndim != 2 or C.shape[1] != nx:
        raise ControllerError(
            f"A, B, C: expected shapes (n,n), (n,1), (p,n), got {A.shape}, {B.shape}, {C.shape}"
        )
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(C))):
        raise ControllerError("A, B, C: expected finite matrices, got non-finite entries")
    if isinstance(N, bool) or not isinstance(N, int | np.integer) or N < 1:
        raise ControllerError(f"N: expected an integer horizon >= 1, got {N!r}")
    ny = C.shape[0]
    Pm = _weight("P", P, ny)
    Qm = _weight("Q", Q, ny)
    Rm = _weight("R", R, 1, strict=True)
    return A, B, C, Pm, Qm, float(Rm[0, 0]), int(N)


def prediction_matrices(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, N: int
) -> tuple[np.ndarray, np.ndarray]:
    """``Phi = [CA; CA^2; ...; CA^N]`` (pN x n) and the block-Toeplitz ``Gamma`` (pN x N)."""
    ny, nx = C.shape
    Phi = np.empty((ny * N, nx))
    markov = np.empty((N, ny))  # markov[j] = C A^j B
    Ak = np.eye(nx)
    for i in range(N):
        markov[i] = (C @ Ak @ B).ravel()
        Ak = A @ Ak
        Phi[ny * i : ny * (i + 1)] = C @ Ak
    rows = np.arange(N)[:, None] - np.arange(N)[None, :]  # block (i, j) = C A^(i-j) B, i >= j
    Gamma = np.where(rows[:, None, :] >= 0, markov[np.clip(rows, 0, None)].transpose(0, 2, 1), 0.0)
    return Phi, Gamma.reshape(ny * N, N)


def gain_batch(A, B, C, P, Q, R, N: int) -> np.ndarray:
    """MPC gain by the appendix's batch formula: ``K = e_1' G^{-1} F Phi`` (1 x n).

    ``G = 2 (Psi + Gamma' Omega Gamma)``, ``F = 2 Gamma' Omega``, ``Omega = blkdiag(Q.., P)``,
    ``Psi = R I``. The control law is ``du = -K (x - x_r)``. Cost O(N^3); use for checks.
    """
    import scipy.linalg  # here: only this check needs it, and it costs ~0.25 s of import time

    A, B, C, Pm, Qm, R, N = _check(A, B, C, P, Q, R, N)
    Phi, Gamma = prediction_matrices(A, B, C, N)
    Omega = scipy.linalg.block_diag(*([Qm] * (N - 1) + [Pm]))
    OG = Omega @ Gamma
    G = 2.0 * (R * np.eye(N) + Gamma.T @ OG)
    F = 2.0 * OG.T
    # G is symmetric positive definite (R > 0): Cholesky solve of G X = F Phi.
    X = scipy.linalg.solve(G, F @ Phi, assume_a="pos")
    return X[:1, :].copy()


def _riccati(A, B, C, Pm, Qm, R: float, N: int, keep: int = 0):
    """Backward Riccati recursion of the finite-horizon LQ problem: ``(S_1, [K_1..K_keep])``.

    ``S_N = C'PC``; for ``i = N-1..1``: ``K_i = (R + B'S_{i+1}B)^{-1} B'S_{i+1}A``,
    ``S_i = C'QC + A'S_{i+1}(A - B K_i)``; the gains of the first ``keep`` stages kept.
    """
    S = C.T @ Pm @ C
    CQC = C.T @ Qm @ C
    At = A.T
    b = B[:, 0]
    first: list[np.ndarray] = []
    for i in range(N - 1, 0, -1):
        SB = S @ b  # (n,)
        SA = S @ A
        K = (b @ SA) / (R + b @ SB)  # (n,)
        S = CQC + At @ (SA - np.outer(SB, K))
        S = 0.5 * (S + S.T)
        if i <= keep:
            first.append(K)
    return S, first[::-1]


def gain_riccati(A, B, C, P, Q, R, N: int) -> np.ndarray:
    """The same gain by the backward Riccati recursion of the finite-horizon LQ problem (O(N)):
    ``K_0 = (R + B'S_1B)^{-1} B'S_1A`` (1 x n), see :func:`_riccati`."""
    A, B, C, Pm, Qm, R, N = _check(A, B, C, P, Q, R, N)
    S, _ = _riccati(A, B, C, Pm, Qm, R, N)
    return _first_gain(A, B, R, S)


def _first_gain(A, B, R: float, S) -> np.ndarray:
    """``K_0 = (R + B'S_1B)^{-1} B'S_1A`` (1 x n) from the recursion's ``S_1``."""
    b = B[:, 0]
    SB = S @ b
    return ((b @ S @ A) / (R + b @ SB))[None, :]


def preview_gains(A, B, C, P, Q, R, N: int, M: int = MAX_PREVIEW) -> np.ndarray:
    """``kp_i`` (i = 1..min(M, N)): the first move's response to the reference of sample ``i``
    ahead, the same on both outputs (1/s per m/s of slip velocity, times N m).

    With a reference that changes over the horizon the optimal first move is
    ``du_0 = -K_0 x + sum_i kp_i r_i``; ``kp_i = beta B' Phi_i' C' W_i 1`` with
    ``beta = (R + B'S_1B)^{-1}``, ``Phi_i = (A - BK_{i-1})...(A - BK_1)`` the closed loop of the
    first stages and ``W_i = Q`` (``P`` at ``i = N``). Their sum over the whole horizon is
    ``K_0 x_r`` for a held reference (``k3 + k4``), so the tail past ``M`` is known.
    """
    A, B, C, Pm, Qm, R, N = _check(A, B, C, P, Q, R, N)
    M = min(M, N)
    S, first = _riccati(A, B, C, Pm, Qm, R, N, keep=M - 1)
    return _preview_from(A, B, C, Pm, Qm, R, N, M, S, first)


def _preview_from(A, B, C, Pm, Qm, R: float, N: int, M: int, S, first) -> np.ndarray:
    """:func:`preview_gains` from the recursion's ``S_1`` and first ``M - 1`` stage gains."""
    b = B[:, 0]
    ones = np.ones(C.shape[0])
    p = b / (R + b @ S @ b)
    kp = np.empty(M)
    for i in range(1, M + 1):
        kp[i - 1] = p @ (C.T @ ((Pm if i == N else Qm) @ ones))
        if i < M:
            p = (A - np.outer(b, first[i - 1])) @ p
    return kp


def ramp_preview(kp: np.ndarray, total: float) -> tuple[float, ...]:
    """``W_m`` (m = 1..len(kp)): the preview term per unit of a reference step spread over the
    next ``m`` samples, ``sum_{i<=m} (i/m) kp_i + sum_{i>m} kp_i`` (``total`` = the sum of every
    ``kp_i`` over the horizon, ``k3 + k4``): ``du_0 += W_m (r_target - r_now)``."""
    i = np.arange(1, kp.size + 1)
    head = np.cumsum(i * kp)
    return tuple(float(head[m - 1] / m + (total - np.sum(kp[:m]))) for m in range(1, kp.size + 1))


@lru_cache(maxsize=8)
def _cached_recursion(Ts, gear, inertia, radius, mass, P, Q, R, N, d=0, a=None) -> tuple:
    """The model and one backward recursion (:func:`_riccati`, the first stages' gains kept for
    the preview), which the gain and the preview share: ``(A, B, C, Pm, Qm, R, N, S, first)``.
    (:func:`gain_riccati` and :func:`preview_gains` each ran it, ~13 ms at N = 1450.)"""
    A, B, C = augmented_model(Ts, gear, inertia, radius, mass)
    if a is not None:
        A, B, C = actuator_augmented_model(A, B, C, d, a)
    A, B, C, Pm, Qm, R, N = _check(A, B, C, np.asarray(P), np.asarray(Q), R, N)
    S, first = _riccati(A, B, C, Pm, Qm, R, N, keep=min(MAX_PREVIEW, N) - 1)
    return A, B, C, Pm, Qm, R, N, S, first


@lru_cache(maxsize=64)
def _cached_gain(Ts, gear, inertia, radius, mass, P, Q, R, N, d=0, a=None) -> tuple[float, ...]:
    A, B, _, _, _, Rf, _, S, _ = _cached_recursion(Ts, gear, inertia, radius, mass, P, Q, R, N,
                                                   d, a)
    K = _first_gain(A, B, Rf, S)
    if not np.all(np.isfinite(K)):
        raise ControllerError(f"MPC gain is not finite for P={P}, Q={Q}, R={R}, N={N}")
    return tuple(float(k) for k in K[0])


@lru_cache(maxsize=64)
def _cached_preview(Ts, gear, inertia, radius, mass, P, Q, R, N, d=0, a=None) -> tuple[float, ...]:
    K = _cached_gain(Ts, gear, inertia, radius, mass, P, Q, R, N, d, a)
    A, B, C, Pm, Qm, Rf, Nn, S, first = _cached_recursion(Ts, gear, inertia, radius, mass, P, Q,
                                                          R, N, d, a)
    kp = _preview_from(A, B, C, Pm, Qm, Rf, Nn, min(MAX_PREVIEW, Nn), S, first)
    return ramp_preview(kp, K[3] + K[4])


def actuator_of(cfg_model, cfg_mpc) -> tuple[int, float] | None:
    """``(d, a)`` of the prediction model's actuator path, None for the paper's model."""
    if cfg_mpc.actuator_model == "none":
        return None
    return actuator_samples(cfg_model.actuator_delay + cfg_model.measurement_delay,
                            cfg_model.actuator_time_constant, cfg_model.Ts)


#: The car the weights P, Q are stated for when ``weight_scaling = "car"``: the default car's
#: gear ratio (-), rear wheel + reflected driveline inertia (kg m^2) and wheel radius (m).
REFERENCE_AXLE = (6.5, 1.1 + 0.5 * (0.045 * 6.5 * 6.5 + 0.15), 0.325)  # (as the runner sums it)


def wheel_gain(gear_ratio: float, wheel_inertia: float, wheel_radius: float) -> float:
    """Slip-velocity acceleration per N m of motor torque on one rear wheel (m/s^2 per N m):
    the prediction model's input gain ``r g / (2 I)`` over Ts."""
    return gear_ratio * wheel_radius / (2.0 * wheel_inertia)


def weight_scale(cfg_model, cfg_mpc) -> float:
    """Factor on P and Q: ``(b_ref / b)^2`` with ``b`` the car's :func:`wheel_gain` and
    ``b_ref`` the reference axle's, so the weights mean the same closed loop in slip velocity
    on every car (the cost ``Q y^2 + R du^2`` with ``v = b du`` is ``Q y^2 + R/b^2 v^2``); 1 with
    ``weight_scaling = "none"`` (the paper's weights in its own units)."""
    if cfg_mpc.weight_scaling == "none":
        return 1.0
    ref = wheel_gain(*REFERENCE_AXLE)
    b = wheel_gain(cfg_model.gear_ratio, cfg_model.wheel_inertia, cfg_model.wheel_radius)
    return (ref / b) ** 2


def _scaled(w, k: float):
    """Weight ``w`` (scalar or 2x2 nested tuple) times ``k``; ``w`` itself when k is 1."""
    if k == 1.0:
        return w
    if isinstance(w, tuple):
        return tuple(tuple(k * x for x in row) for row in w)
    return k * w


def _gain_key(cfg_model, cfg_mpc) -> tuple:
    """The arguments of the cached gain computations for a ModelConfig and MPCConfig."""
    act = actuator_of(cfg_model, cfg_mpc)
    k = weight_scale(cfg_model, cfg_mpc)
    return (cfg_model.Ts, cfg_model.gear_ratio, cfg_model.wheel_inertia, cfg_model.wheel_radius,
            cfg_model.mass, _scaled(cfg_mpc.P, k), _scaled(cfg_mpc.Q, k), float(cfg_mpc.R),
            int(cfg_mpc.N), *(act if act is not None else ()))


def mpc_gain(cfg_model, cfg_mpc) -> tuple[float, ...]:
    """Gain (5 floats, or 6 + d with the actuator path) for a ModelConfig and MPCConfig; cached,
    so a tuner changing P, Q, N only pays for the new combinations."""
    return _cached_gain(*_gain_key(cfg_model, cfg_mpc))


def mpc_preview(cfg_model, cfg_mpc) -> tuple[float, ...]:
    """The ramp preview table ``W_1..W_M`` (:func:`ramp_preview`), () when it is off."""
    if not cfg_mpc.reference_preview:
        return ()
    return _cached_preview(*_gain_key(cfg_model, cfg_mpc))


@dataclass(slots=True)
class MPCParams:
    """Run-time MPC parameters: the gain ``K = (k0..k4, kt, kz_1..kz_d)`` and the actuator
    path (``d`` samples, pole ``a``; kt = kz = 0 for the paper's model); :mod:`.params`."""

    C_PREFIX: ClassVar[str] = "MPC_"
    k0: float = param("on d omega_L (N m s/rad)")
    k1: float = param("on d omega_R (N m s/rad)")
    k2: float = param("on d v_x (N m s/m)")
    k3: float = param("on the left slip-velocity error (N m s/m)")
    k4: float = param("on the right slip-velocity error (N m s/m)")
    kt: float = param("on the torque increment at the wheels (-)", default=0.0)
    # in the C one constant per delay sample, MPC_KZ0.. (codegen.generate writes them)
    kz: tuple[float, ...] = param("on du(k-1), ..., du(k-d) in the delay line (-)", c=None,
                                  default=())
    d: int = param("actuator + measurement delay of the model (samples)", default=0)
    n_preview: int = param("samples of a reference ramp previewed (0: off)", default=0)
    a: float = param("pole of the actuator lag of the model (-)", default=0.0)
    v_gain: float = param("below this speed the error is scaled up (m/s)", default=0.0)
    v_floor: float = param("speed at which that scaling is held (m/s)", default=1.0)
    # in the C's gain table, after the gains
    preview: tuple[float, ...] = param(
        "W_m of a reference ramp over m samples (N m s/m)", c=None, default=())


@dataclass(slots=True)
class MPCState:
    """Previous plant state ``x_p(k-1)`` used to form ``dx_p`` (rad/s, rad/s, m/s), and the
    actuator path's increments: ``dtm`` at the wheels (N m), ``z[j] = du(k-1-j)`` (N m)."""

    wl_prev: float = 0.0
    wr_prev: float = 0.0
    vx_prev: float = 0.0
    dtm: float = 0.0
    z: list[float] = field(default_factory=lambda: [0.0] * MAX_DELAY)


def mpc_params(cfg_model, cfg_mpc) -> MPCParams:
    """Compile run-time parameters from the configuration (computes the gain if new)."""
    k = mpc_gain(cfg_model, cfg_mpc)
    act = actuator_of(cfg_model, cfg_mpc)
    d, a = act if act is not None else (0, 0.0)
    v_gain = float(cfg_mpc.low_speed_gain)
    preview = mpc_preview(cfg_model, cfg_mpc)
    return MPCParams(k0=k[0], k1=k[1], k2=k[2], k3=k[3], k4=k[4],
                     kt=k[5] if len(k) > 5 else 0.0, kz=tuple(k[6:]), d=d, a=a, v_gain=v_gain,
                     v_floor=v_gain / float(cfg_mpc.low_speed_gain_max), preview=preview,
                     n_preview=len(preview))


def mpc_ramp_preview(r_now: float, r_target: float, n_left: int, p: MPCParams) -> float:
    """The increment (N m) that previews a reference moving linearly from ``r_now`` to
    ``r_target`` (m/s of slip velocity) over the next ``n_left`` samples (0 when off or none)."""
    m = p.n_preview
    if n_left < 1 or m == 0:
        return 0.0
    w = p.preview[(n_left if n_left < m else m) - 1]
    return w * (r_target - r_now)


def mpc_actuator(state: MPCState, du: float, p: MPCParams) -> None:
    """Advance the actuator path by the increment ``du`` (N m) of the torque actually commanded
    this sample (after the limits; also while the driver commands), as the model does."""
    d = p.d
    if d > 0:
        state.dtm = p.a * state.dtm + (1.0 - p.a) * state.z[d - 1]
        for j in range(d - 1, 0, -1):
            state.z[j] = state.z[j - 1]
        state.z[0] = du
    else:
        state.dtm = p.a * state.dtm + (1.0 - p.a) * du
    if -TINY < state.dtm < TINY:  # a decayed lag would stick at a subnormal (100x slower maths)
        state.dtm = 0.0


def mpc_update(
    state: MPCState, wl: float, wr: float, vx: float, r_l: float, r_r: float, radius: float,
    p: MPCParams,
) -> float:
    """One MPC step: returns ``du = -K (x - x_r)`` (N m) and stores ``x_p(k)`` in ``state``.

    ``wl, wr`` rear wheel speeds (rad/s), ``vx`` vehicle speed (m/s), ``r_l, r_r`` slip-velocity
    references (m/s), ``radius`` the rear wheels' rolling radius this sample (m). Plain float
    arithmetic (maps onto the exported C).
    """
    yl = slip_velocity_scalar(wl, vx, radius)
    yr = slip_velocity_scalar(wr, vx, radius)
    g = 1.0  # low speed: the tracking error's weight held (MPCConfig.low_speed_gain)
    vg = p.v_gain
    if vx < vg and vg > 0.0:  # (v_gain 0: off)
        g = vg / (vx if vx > p.v_floor else p.v_floor)
    du = -(
        p.k0 * (wl - state.wl_prev)
        + p.k1 * (wr - state.wr_prev)
        + p.k2 * (vx - state.vx_prev)
        + g * (p.k3 * (yl - r_l) + p.k4 * (yr - r_r))
    )
    if p.d or p.kt:  # the actuator path's states (the paper's model has none)
        acc = p.kt * state.dtm
        if p.d > 0:  # (an empty range still costs a loop set-up on the hot path)
            for j in range(p.d):
                acc += p.kz[j] * state.z[j]
        du -= acc
    state.wl_prev = wl
    state.wr_prev = wr
    state.vx_prev = vx
    return du
