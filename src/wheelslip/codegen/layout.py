"""The C structs of the exported controller, defined once here.

The header template renders these field lists into ``wheelslip_ctrl_inputs``,
``wheelslip_ctrl_outputs`` and ``wheelslip_ctrl_state``; :func:`ctypes_struct` builds the matching
``ctypes.Structure`` for the loader, and :mod:`.loader` checks the sizes against the compiled
``sizeof`` so the two can never drift apart.

A field is ``(name, kind, length, comment)``: ``kind`` is ``"real"`` (``ws_real``: ``double``, or
``float`` in the float build) or ``"int"`` (``int32_t``); ``length`` 0 means a scalar.
"""

from __future__ import annotations

import ctypes
from typing import NamedTuple

from ..control.mpc import MAX_DELAY


class Field(NamedTuple):
    name: str
    kind: str  #: "real" or "int"
    length: int  #: 0 for a scalar, else a fixed array length
    comment: str


WHEELS = ("FL", "FR", "RL", "RR")  #: the order of every wheel array
N_WHEELS = len(WHEELS)
N_GAIN = 5  #: MPC gain K = (k0..k4) on the plant states (kt, kz on the actuator path)
MPC_MAX_DELAY = MAX_DELAY  #: the delay line of the MPC's actuator model

#: One controller sample of input, the fields of :class:`wheelslip.signals.Measurement` the ECU has
#: (``t`` is left out: the controller runs at a fixed period and never reads the time).
INPUT_FIELDS = (
    Field("wheel_speed", "real", N_WHEELS, "wheel speeds FL, FR, RL, RR (rad/s)"),
    Field("ax", "real", 0, "longitudinal acceleration, vehicle frame (m/s^2)"),
    Field("ay", "real", 0, "lateral acceleration, vehicle frame (m/s^2)"),
    Field("yaw_rate", "real", 0, "yaw rate (rad/s), positive left"),
    Field("vx_est", "real", 0, "vehicle speed from the undriven front wheels (m/s)"),
    Field("torque_request", "real", 0, "driver's motor torque request (N m)"),
    Field("brake_pedal", "real", 0, "driver's hydraulic brake demand (0..1)"),
    Field("steering", "real", 0, "road-wheel steering angle (rad), positive left"),
    Field("ground_speed", "real", 0, "ground-speed sensor, vx at the CoG (m/s); read only if "
          "the car has one (NaN: no reading)"),
)

#: The command (:class:`wheelslip.signals.Command`) and the telemetry of the Python diagnostics.
OUTPUT_FIELDS = (
    Field("motor_torque", "real", 0, "motor torque command (N m)"),
    Field("active", "int", 0, "1 while slip control overrides the driver"),
    Field("kappa_ref", "real", 0, "signed slip reference in use (-)"),
    Field("mode", "int", 0, "WHEELSLIP_MODE_DRIVER, _ACTIVE, _HOLD or _FAULT"),
    Field("kappa_hat", "real", 0, "estimated optimal slip magnitude (-)"),
    Field("xi", "real", 0, "ESC gradient estimate"),
    Field("esc_enabled", "int", 0, "1 while the ESC integrator runs"),
    Field("kappa_est", "real", 0, "mean rear slip, paper definition, signed (-)"),
    Field("smc_s", "real", 0, "sliding-mode switching variable (m/s^2)"),
    Field("stability_scale", "real", 0, "torque cap of the stability layer (1: none)"),
    Field("beta_est", "real", 0, "kinematic sideslip estimate (rad)"),
    Field("yaw_rate_error", "real", 0, "oversteer yaw rate above the reference (rad/s)"),
    Field("esc_hold", "int", 0, "samples the ESC still rejects gradient samples"),
    Field("vx_est", "real", 0, "vehicle speed the controller used (m/s)"),
    Field("vx_var", "real", 0, "variance of the speed estimate (m^2/s^2)"),
    Field("fault_code", "int", 0, "latched sensor faults, WHEELSLIP_FAULT_* bits (0: none)"),
)

#: Channels recorded from the ECU side each period (measurement, driver, controller): the
#: flattened C inputs in :data:`INPUT_FIELDS` order (the wheel speeds one per wheel) but the
#: optional ones (:data:`OPTIONAL_INPUT_CHANNELS`), then the command, the first three
#: :data:`OUTPUT_FIELDS`. The FMU's default channel map pairs them so.
ECU_CHANNELS = (
    "meas_omega_FL",
    "meas_omega_FR",
    "meas_omega_RL",
    "meas_omega_RR",
    "meas_ax",
    "meas_ay",
    "meas_yaw_rate",
    "vx_est",
    "torque_request",
    "brake_pedal",
    "steering",
    "motor_torque_cmd",
    "ctrl_active",
    "kappa_ref",
)
#: C inputs of sensors a car may lack, and the channel each is recorded as on a car that has the
#: sensor (absent from :data:`ECU_CHANNELS`: a run without it records what it always did).
OPTIONAL_INPUT_CHANNELS = {"ground_speed": "meas_ground_speed"}
#: Order of the C inputs written each period (the fields of the inputs struct).
C_INPUTS = tuple(f.name for f in INPUT_FIELDS)
#: The C output field of each numeric diagnostic whose name is not the field's own.
C_DIAG_FIELD = {"mode_id": "mode"}

#: The setters' copies of parameters (C only: in Python they are parameters, recompiled when the
#: configuration changes); the generated code reads these where Python reads the parameter.
SETTER_FIELDS = frozenset(
    ("a_kappa", "a_0", "kappa_min", "kappa_max", "torque_min", "torque_max", "enabled", "gain_set")
)

#: All memory of the stack: the run-time parameters the setters change, then one group per block
#: (the slots of :class:`wheelslip.control.stack.StackState`, flattened with a block prefix). The
#: fields are the Python state's (generation fails if they differ, see
#: :func:`wheelslip.codegen.generate.check_state_layout`); the order and the comments are the C
#: ABI, fixed here for the ctypes users of the library.
STATE_FIELDS = (
    Field("a_kappa", "real", 0, "lateral map: |a_y| where the reduction starts (m/s^2)"),
    Field("a_0", "real", 0, "lateral map: |a_y| where the reference reaches 0 (m/s^2)"),
    Field("kappa_min", "real", 0, "lower end of the slip search range (-)"),
    Field("kappa_max", "real", 0, "upper end of the slip search range (-)"),
    Field("esc_on", "int", 0, "1: extremum seeking may run; 0: kappa_hat is held"),
    Field("torque_min", "real", 0, "derated most negative torque (N m), >= TORQUE_MIN"),
    Field("torque_max", "real", 0, "derated largest torque (N m), <= TORQUE_MAX"),
    Field("enabled", "int", 0, "master switch: 1 slip control, 0 the driver's request alone"),
    Field("gain_set", "int", 0, "MPC gain set in use (0 .. WHEELSLIP_CTRL_GAIN_SETS - 1)"),
    Field("sup_active", "int", 0, "supervisor: control active"),
    Field("sup_direction", "real", 0, "supervisor: +1 traction, -1 braking, 0 neutral"),
    Field("sup_t_active", "real", 0, "supervisor: time since activation (s)"),
    Field("sup_n_active", "int", 0, "supervisor: samples since activation (the ESC delay rule)"),
    Field("sup_u_prev", "real", 0, "supervisor: torque of the last sample (N m)"),
    Field("sup_fault_count", "int", 0, "supervisor: consecutive bad samples"),
    Field("sup_mode", "int", 0, "supervisor: WHEELSLIP_MODE_*"),
    Field("sup_have_prev", "int", 0, "supervisor: x_p(k-1) is valid"),
    Field("sup_kl_prev", "real", 0, "supervisor: rear-left slip of the last sample (-)"),
    Field("sup_kr_prev", "real", 0, "supervisor: rear-right slip of the last sample (-)"),
    Field("sup_k_start", "real", 0, "supervisor: slip at the last start, its direction's (-)"),
    Field("sup_road_drive", "real", 0, "supervisor: torque the road carried in traction (N m)"),
    Field("sup_road_brake", "real", 0, "supervisor: torque the road carried braking (N m)"),
    Field("mpc_wl_prev", "real", 0, "MPC: rear-left wheel speed of the last sample (rad/s)"),
    Field("mpc_wr_prev", "real", 0, "MPC: rear-right wheel speed of the last sample (rad/s)"),
    Field("mpc_vx_prev", "real", 0, "MPC: vehicle speed of the last sample (m/s)"),
    Field("mpc_dtm", "real", 0, "MPC: torque increment at the wheels, actuator model (N m)"),
    Field("mpc_z", "real", MPC_MAX_DELAY, "MPC: commanded increments in the delay line (N m)"),
    Field("pid_integ", "real", 0, "PID: integrator (N m)"),
    Field("pid_deriv", "real", 0, "PID: filtered derivative (N m)"),
    Field("pid_kappa_prev", "real", 0, "PID: slip of the last sample (-)"),
    Field("esc_kappa_hat", "real", 0, "ESC: estimate in use, paper slip of its direction (-)"),
    Field("esc_hat_drive", "real", 0, "ESC: traction estimate (ISO slip if symmetric) (-)"),
    Field("esc_hat_brake", "real", 0, "ESC: braking estimate (-)"),
    Field("esc_hold", "int", 0, "ESC: samples left in which gradient samples are rejected"),
    Field("esc_n_bound", "int", 0, "ESC: consecutive adapting samples at a bound"),
    Field("esc_ha_ms", "real", 0, "ESC: running mean square of H(a_x) (m^2/s^4)"),
    Field("esc_phase", "real", 0, "ESC: perturbation phase (rad)"),
    Field("esc_k_z1", "real", 0, "ESC: slip high-pass state 1"),
    Field("esc_k_z2", "real", 0, "ESC: slip high-pass state 2"),
    Field("esc_a_z1", "real", 0, "ESC: acceleration high-pass state 1"),
    Field("esc_a_z2", "real", 0, "ESC: acceleration high-pass state 2"),
    Field("esc_xi", "real", 0, "ESC: gradient estimate"),
    Field("esc_xi_m", "real", 0, "ESC: running mean of the accepted gradient samples"),
    Field("esc_xi_ms", "real", 0, "ESC: their running mean square"),
    Field("esc_perf_m", "real", 0, "ESC: running mean of the performance signal (m/s^2)"),
    Field("esc_hk2_m", "real", 0, "ESC: running mean square of H(kappa)"),
    Field("esc_slope_drive", "real", 0, "ESC: traction estimate's change per speed scale (-)"),
    Field("esc_slope_brake", "real", 0, "ESC: braking estimate's change per speed scale (-)"),
    Field("esc_x_last", "real", 0, "ESC: speed coordinate of the last adapting sample (-)"),
    Field("esc_n_drive", "int", 0, "ESC: adapting samples of the traction estimate (capped)"),
    Field("esc_n_brake", "int", 0, "ESC: adapting samples of the braking estimate (capped)"),
    Field("esc_enabled", "int", 0, "ESC: integrator running"),
    Field("esc_primed", "int", 0, "ESC: filters initialised"),
    Field("smc_rho", "real", 0, "SMC: ramp rho (m/s^2)"),
    Field("smc_rho0", "real", 0, "SMC: rho at the start of the event (float build) (m/s^2)"),
    Field("smc_n", "int", 0, "SMC: samples since the start of the event (float build)"),
    Field("smc_kappa_hat", "real", 0, "SMC: estimate (-)"),
    Field("smc_s", "real", 0, "SMC: switching variable (m/s^2)"),
    Field("stab_beta", "real", 0, "stability: kinematic sideslip estimate (rad)"),
    Field("stab_r_ref", "real", 0, "stability: lagged yaw-rate reference (rad/s)"),
    Field("stab_scale", "real", 0, "stability: torque scale in [0, 1]"),
    Field("stab_yaw_error", "real", 0, "stability: oversteer yaw rate (rad/s)"),
    Field("stab_path_error", "real", 0, "stability: lagged yaw rate beyond the path's (rad/s)"),
    Field("speed_vx", "real", 0, "speed estimator: estimate (m/s)"),
    Field("speed_var", "real", 0, "speed estimator: variance (m^2/s^2)"),
    Field("speed_n_reject", "int", 0, "speed estimator: samples with every usable wheel gated"),
    Field("speed_gap", "real", 0, "speed estimator: wheels minus estimate as that count began"),
    Field("speed_primed", "int", 0, "speed estimator: initialised"),
    Field("speed_z_prev", "real", 2, "speed estimator: axle road speeds, last sample (m/s)"),
    Field("speed_direction", "int", 0, "speed estimator: +1 driven, -1 braked, 0 neither/both"),
    Field("speed_n_direction", "int", 0, "speed estimator: samples in that direction (capped)"),
    Field("speed_n_beyond_front", "int", 0, "speed estimator: samples the front axle read beyond"),
    Field("speed_n_beyond_rear", "int", 0, "speed estimator: samples the rear axle read beyond"),
    Field("plaus_w_prev", "real", N_WHEELS, "plausibility: last plausible wheel speeds (rad/s)"),
    Field("plaus_n_since", "int", 0, "plausibility: samples since those (0: none yet)"),
    Field("diag_code", "int", 0, "diagnosis: latched fault_code"),
    Field("diag_w", "real", N_WHEELS, "diagnosis: wheel speeds used, failed ones replaced"),
    Field("diag_last", "real", N_WHEELS, "diagnosis: last raw wheel speeds (rad/s)"),
    Field("diag_z", "real", N_WHEELS, "diagnosis: wheel speeds at the centre line (m/s)"),
    Field("diag_away", "real", N_WHEELS, "diagnosis: samples since a wheel jumped away"),
    Field("diag_jumps", "real", N_WHEELS, "diagnosis: leaky count of jumps"),
    Field("diag_neg", "real", N_WHEELS, "diagnosis: samples reading backwards"),
    Field("diag_same", "real", N_WHEELS, "diagnosis: samples repeating exactly"),
    Field("diag_anchor", "real", N_WHEELS, "diagnosis: speed as the repetition began (m/s)"),
    Field("diag_low", "real", N_WHEELS, "diagnosis: samples reading low"),
    Field("diag_apart", "real", 2, "diagnosis: front wheels' samples apart"),
    Field("diag_primed", "int", 0, "diagnosis: last raw wheel speeds valid"),
    Field("diag_prev", "real", N_WHEELS, "diagnosis: the raw wheel speeds before (rad/s)"),
    Field("diag_kinks", "real", N_WHEELS, "diagnosis: leaky count of kinks"),
    Field("diag_primed2", "int", 0, "diagnosis: those valid"),
    Field("diag_n_front_free", "int", 0, "diagnosis: samples without hydraulic brake"),
    Field("diag_n_rear_free", "int", 0, "diagnosis: samples without brake and regen"),
    Field("diag_n_rear_undriven", "int", 0, "diagnosis: samples without drive torque"),
    Field("diag_ax_on", "int", 0, "diagnosis: a_x observer running"),
    Field("diag_vh", "real", 0, "diagnosis: a_x observer's speed (m/s)"),
    Field("diag_bh", "real", 0, "diagnosis: a_x observer's offset (m/s^2)"),
    Field("diag_ax_bias", "real", 0, "diagnosis: a_x offset at detection (m/s^2)"),
    Field("diag_n_pred", "int", 0, "diagnosis: samples the a_x observer predicted alone"),
    Field("diag_was_quiet", "int", 0, "diagnosis: no front wheel suspect last sample"),
    Field("diag_n_ax", "int", 0, "diagnosis: samples of a_x offset"),
    Field("diag_e_w", "real", 0, "diagnosis: lagged yaw rate minus the wheels' (rad/s)"),
    Field("diag_e_a", "real", 0, "diagnosis: lagged yaw rate minus a_y / v (rad/s)"),
    Field("diag_n_yaw", "int", 0, "diagnosis: samples of yaw-rate disagreement"),
    Field("diag_n_ay", "int", 0, "diagnosis: samples of a_y disagreement"),
    Field("diag_r_st", "real", 0, "diagnosis: lagged yaw rate of the steering (rad/s)"),
    Field("diag_n_steer", "int", 0, "diagnosis: samples of steering disagreement"),
    Field("diag_n_alike", "int", 0, "diagnosis: samples the rear wheels read alike"),
    Field("diag_fb", "real", 0, "diagnosis: torque share of the fallback ramp (-)"),
    Field("diag_prev2", "real", N_WHEELS, "diagnosis: the raw wheel speeds before those"),
    Field("diag_primed3", "int", 0, "diagnosis: those valid"),
    Field("diag_sev", "real", N_WHEELS, "diagnosis: samples since a one-sample step"),
    Field("diag_scnt", "real", N_WHEELS, "diagnosis: such steps since then"),
    Field("diag_s_base", "real", N_WHEELS, "diagnosis: the wheel after such a step (rad/s)"),
    Field("diag_s_slope", "real", N_WHEELS, "diagnosis: the slope around it (rad/s/sample)"),
    Field("diag_s_tol", "real", N_WHEELS, "diagnosis: half of it (rad/s)"),
    Field("diag_kv", "real", N_WHEELS, "diagnosis: mean square second difference (rad^2/s^2)"),
    Field("diag_n_noise", "real", N_WHEELS, "diagnosis: samples of noise"),
    Field("diag_tq_p", "real", 0, "diagnosis: the command through the motor's lag (N m)"),
    Field("diag_tq_tp", "real", 0, "diagnosis: its torque at the wheels, last sample (N m)"),
    Field("diag_tq_r", "real", 0, "diagnosis: filtered torque residual (N m)"),
    Field("diag_tq_a", "real", 0, "diagnosis: filtered |commanded wheel torque| (N m)"),
    Field("diag_tq_d", "real", 0, "diagnosis: filtered |its change per sample| (N m)"),
    Field("diag_n_tq", "int", 0, "diagnosis: samples of torque disagreement"),
    Field("vx", "real", 0, "vehicle speed used in the last sample (m/s)"),
    Field("kappa_est", "real", 0, "mean rear slip of the last sample (-)"),
    Field("kappa_ref", "real", 0, "signed slip reference of the last sample (-)"),
)

REALS = {"double": ctypes.c_double, "float": ctypes.c_float}

#: Argument of ``wheelslip_ctrl_sizeof``.
SIZEOF_STATE, SIZEOF_INPUTS, SIZEOF_OUTPUTS, SIZEOF_REAL = 0, 1, 2, 3


def ctypes_struct(name: str, fields: tuple[Field, ...], real: str) -> type[ctypes.Structure]:
    """A ``ctypes.Structure`` subclass with the layout of the generated C struct."""
    rt = REALS[real]
    spec = []
    for f in fields:
        base = rt if f.kind == "real" else ctypes.c_int32
        spec.append((f.name, base * f.length if f.length else base))
    return type(name, (ctypes.Structure,), {"_fields_": spec})


def struct_sizes(real: str) -> dict[str, int]:
    """Bytes of the state, inputs and outputs structs on this machine's C ABI."""
    return {
        "state": ctypes.sizeof(ctypes_struct("S", STATE_FIELDS, real)),
        "inputs": ctypes.sizeof(ctypes_struct("I", INPUT_FIELDS, real)),
        "outputs": ctypes.sizeof(ctypes_struct("O", OUTPUT_FIELDS, real)),
        "real": ctypes.sizeof(REALS[real]),
    }
