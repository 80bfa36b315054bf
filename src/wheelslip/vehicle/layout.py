"""Layout of the plant's arrays: the state vector ``x`` (``X_*``), the parameter vector ``par``
(vehicle block ``P_*``, then the tire's packed coefficients at ``OFF_TIRE``, the state bounds at
``OFF_BOUNDS``, the road at ``OFF_ROAD``), the recorder outputs (``O_*``, :data:`CHANNELS`) and
the inputs ``u`` (:data:`NU`). Indices only: :mod:`.packing` fills ``par``, :mod:`.dynamics` reads
them.
"""

from __future__ import annotations

from ..tire.coefficients import N_COEF

WHEELS = ("FL", "FR", "RL", "RR")

# ---------------------------------------------------------------- state layout
X_X, X_Y, X_PSI, X_VX, X_VY, X_R, X_S = 0, 1, 2, 3, 4, 5, 6
X_OM = 7  # 4 wheel spin speeds (rad/s)
X_KT = 11  # 4 transient longitudinal slips kappa' (-)
X_AT = 15  # 4 transient lateral slips alpha' = tan(alpha) (-)
X_WM = 19  # motor speed (rad/s)
X_THL, X_THR = 20, 21  # half-shaft twist angles, left and right (rad)
X_TM = 22  # motor torque (output of the first-order lag) (N m)
X_BR = 23  # hydraulic brake pressure as a fraction of full pedal (-)
X_AXF, X_AYF = 24, 25  # filtered tire-force accelerations for load transfer (m/s^2)
NX = 26

STATE_NAMES: tuple[str, ...] = (
    ("x", "y", "yaw", "vx", "vy", "yaw_rate", "distance")
    + tuple(f"omega_{w}" for w in WHEELS)
    + tuple(f"kappa_t_{w}" for w in WHEELS)
    + tuple(f"alpha_t_{w}" for w in WHEELS)
    + (
        "motor_speed",
        "twist_RL",
        "twist_RR",
        "motor_torque",
        "brake_pressure",
        "ax_filt",
        "ay_filt",
    )
)

# ---------------------------------------------------------------- parameter layout
(
    P_M, P_IZ, P_A, P_B, P_H, P_TF, P_TR, P_CHI, P_TAU_LT,
    P_KDRAG, P_KDOWN, P_ABAL,
    P_TMAX, P_PMAX, P_TREG, P_PREG, P_WFADE, P_TAU_M, P_JEQ, P_G, P_ETA, P_BV,
    P_KSH, P_CSH, P_PRE, P_RAMP_D, P_RAMP_C, P_W0,
    P_TBMAX, P_TBBAL, P_TAU_B, P_TAU_H,
    P_IWF, P_IWR, P_GAMF, P_GAMR, P_GRAV, P_WMAX,
) = range(38)
N_VEH = 38
OFF_TIRE = N_VEH
OFF_BOUNDS = OFF_TIRE + N_COEF
OFF_ROAD = OFF_BOUNDS + NX

# ---------------------------------------------------------------- outputs (recorder channels)
_PER_WHEEL = (
    "omega", "kappa", "kappa_t", "alpha", "fx", "fy", "fz", "mu", "re", "vx_wheel",
    "brake_torque", "power_slip",
)
CHANNELS: tuple[str, ...] = (
    ("x", "y", "yaw", "vx", "vy", "yaw_rate", "distance", "ax", "ay")
    + tuple(f"{q}_{w}" for q in _PER_WHEEL for w in WHEELS)
    + (
        "motor_torque",
        "motor_torque_target",
        "motor_speed",
        "lsd_torque",
        "lsd_speed_diff",
        "shaft_torque_RL",
        "shaft_torque_RR",
        "power_motor",
        "power_aero",
        "power_roll",
        "power_lsd",
        "power_driveline",
        "power_brake",
        "kinetic_energy",
        "drag",
        "downforce",
    )
)
# offsets of the output blocks
O_X, O_VX, O_AX, O_AY = 0, 3, 7, 8
O_WHEEL = 9
(O_OM, O_KAP, O_KT, O_ALP, O_FX, O_FY, O_FZ, O_MU, O_RE, O_VXW, O_TB, O_PSL) = (
    O_WHEEL + 4 * i for i in range(len(_PER_WHEEL))
)
O_REST = O_WHEEL + 4 * len(_PER_WHEEL)
(
    O_TM, O_TMT, O_WM, O_TC, O_DW, O_TSHL, O_TSHR, O_PM, O_PAERO, O_PROLL, O_PLSD, O_PDL,
    O_PBR, O_KE, O_DRAG, O_DOWN,
) = range(O_REST, O_REST + 16)
NOUT = O_REST + 16
assert NOUT == len(CHANNELS)

#: Number of inputs ``u`` = (motor torque command after the transport delay (N m),
#: brake pedal 0..1 (-), steering angle of the front wheels (rad)).
NU = 3
