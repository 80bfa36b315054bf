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
NX = 26  # the rear-axle layout's states; the other layouts append theirs (NX_OF)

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

# ---------------------------------------------------------------- drivetrain layouts
#: The drivetrain layouts (``[vehicle.drivetrain] layout``), by their code in ``par[P_LAYOUT]``.
LAYOUT_REAR_AXLE_LSD, LAYOUT_AXLE_MOTORS, LAYOUT_IN_WHEEL = 0, 1, 2
LAYOUTS: tuple[str, ...] = ("rear-axle-lsd", "axle-motors", "in-wheel")
#: Most motors a layout has (four in-wheel motors).
N_MOTOR_MAX = 4
#: The motors of each layout, named, in the plant's order: the rear (axle or left wheel) first,
#: so that motor 0 is the rear motor in every layout and ``u[0]`` its command.
MOTOR_NAMES: dict[str, tuple[str, ...]] = {
    "rear-axle-lsd": ("rear",),
    "axle-motors": ("rear", "front"),
    "in-wheel": ("RL", "RR", "FL", "FR"),
}
#: How a motor drives: through a differential and two compliant half shafts to an axle, or
#: rigidly (through its reduction) to one wheel.
KIND_AXLE, KIND_WHEEL = 0, 1

# extra states of the multi-motor layouts, after the rear-axle layout's NX_BASE
X_WM2 = 26  # axle-motors: front motor speed (rad/s)
X_THL2, X_THR2 = 27, 28  # axle-motors: front half-shaft twists (rad)
X_TM2 = 29  # axle-motors: front motor torque (lag output) (N m)
X_TMW = 26  # in-wheel: the four motor torques (lag outputs), motor order RL, RR, FL, FR (N m)
#: State length of each layout (the rear-axle layout's is NX_BASE) and the longest.
NX_BASE = NX
NX_OF: tuple[int, ...] = (NX_BASE, NX_BASE + 4, NX_BASE + 4)
NX_MAX = max(NX_OF)

#: Extra state names of each layout.
EXTRA_STATE_NAMES: dict[str, tuple[str, ...]] = {
    "rear-axle-lsd": (),
    "axle-motors": ("motor_speed_front", "twist_FL", "twist_FR", "motor_torque_front"),
    "in-wheel": tuple(f"motor_torque_{w}" for w in MOTOR_NAMES["in-wheel"]),
}

# ---------------------------------------------------------------- parameter layout
(
    P_M, P_IZ, P_A, P_B, P_H, P_TF, P_TR, P_CHI, P_TAU_LT,
    P_KDRAG, P_KDOWN, P_ABAL,
    P_TBMAX, P_TBBAL, P_TAU_B, P_TAU_H,
    P_IWF, P_IWR, P_GAMF, P_GAMR, P_GRAV,
    P_LAYOUT, P_NMOT, P_NX, P_ODRV,
) = range(25)
N_BODY = 25
#: A motor's block (``par[OFF_MOTOR + m * N_MOTOR + M_*]``): its limits, lag, reflected inertia
#: and reduction, and how it drives (``M_KIND``: an axle through a differential, whose shafts and
#: LSD follow, or one wheel), the indices of its states and of its command in ``u``.
(
    M_TMAX, M_PMAX, M_TREG, M_PREG, M_WFADE, M_TAU, M_JEQ, M_G, M_ETA, M_BV, M_WMAX,
    M_KSH, M_CSH, M_PRE, M_RAMP_D, M_RAMP_C, M_W0,
    M_KIND, M_WHEEL, M_XTM, M_XWM, M_XTH, M_U, M_ND, M_OUT, M_OLSD,
) = range(26)
N_MOTOR = 26
OFF_MOTOR = N_BODY
N_VEH = OFF_MOTOR + N_MOTOR_MAX * N_MOTOR
OFF_TIRE = N_VEH
OFF_BOUNDS = OFF_TIRE + N_COEF
OFF_ROAD = OFF_BOUNDS + NX_MAX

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

#: Number of inputs ``u`` = (motor 0's torque command before its transport delay (N m),
#: brake pedal 0..1 (-), steering angle of the front wheels (rad), then the commands of motors
#: 1.. of a multi-motor layout (N m)).
NU = 3 + N_MOTOR_MAX - 1


def motor_input(m: int) -> int:
    """Index in ``u`` of motor ``m``'s torque command."""
    return 0 if m == 0 else 2 + m


def extra_channels(layout: str) -> tuple[str, ...]:
    """The recorder channels a layout adds after :data:`CHANNELS` (none for the rear-axle
    layout): each motor's torque, its target and its speed; for a layout driving the front
    wheels their drive torques; for a front axle motor its LSD's torque and speed difference."""
    names = MOTOR_NAMES[layout]
    if len(names) == 1:
        return ()
    out = tuple(f"{q}_{n}" for n in names for q in ("motor_torque", "motor_torque_target",
                                                     "motor_speed"))
    out += ("drive_torque_FL", "drive_torque_FR")
    if layout == "axle-motors":
        out += ("lsd_torque_front", "lsd_speed_diff_front")
    return out


#: Most recorder channels a layout has.
NOUT_MAX = NOUT + max(len(extra_channels(n)) for n in LAYOUTS)
