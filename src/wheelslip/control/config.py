"""Configuration of the slip-control stack (pydantic, strict, frozen).

Every controller parameter lives here, with the paper's values as defaults where the paper gives
them (P = Q = 250, R = 1, N = 1450, ESC 1 Hz / 0.5 %, activation delay 1 s, a_y threshold 1 m/s^2).
Vehicle-side numbers (gear ratio, inertia, radius, mass, torque limits) are plain fields; the runner
maps the vehicle configuration onto them.

Build from a dict with :func:`controller_config` (one-line :class:`~wheelslip.errors.ConfigError`
naming the field), change fields with :func:`update_config` (validated again).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from ..config import HASH_NEUTRAL, StrictModel, deep_merge, validate
from ..rules import (
    DOWNFORCE_SHARE_MAX,
    PAPER_N,
    PAPER_P,
    PAPER_Q,
    SLIP_CLAMP,
    check_lateral_order,
    check_weight,
)

Weight = float | tuple[tuple[float, float], tuple[float, float]]


class ModelConfig(StrictModel):
    """Prediction-model and slip-estimation parameters of the rear axle (SI units)."""

    Ts: float = Field(0.005, gt=0.0, description="controller sample time (s)")
    gear_ratio: float = Field(10.0, gt=0.0, description="motor-to-wheel gear ratio gamma (-)")
    wheel_inertia: float = Field(
        1.8, gt=0.0, description="rear wheel + reflected driveline inertia I_xx (kg m^2)"
    )
    wheel_radius: float = Field(0.33, gt=0.0, description="fixed rear wheel radius r_w (m)")
    mass: float = Field(1200.0, gt=0.0, description="vehicle mass m (kg), in B_d only")
    wheelbase: float = Field(3.0, gt=0.0, description="wheelbase L (m), stability layer")
    cg_to_rear: float = Field(
        1.35, gt=0.0, description="CoG to rear axle b (m), stability layer"
    )
    actuator_delay: float = Field(
        0.0025, ge=0.0, description="transport delay command -> motor torque (s)"
    )
    actuator_time_constant: float = Field(
        0.005, ge=0.0, description="first-order lag of the motor torque (s)"
    )
    measurement_delay: float = Field(0.0, ge=0.0, description="wheel-speed sensor delay (s)")
    load_radius: bool = Field(
        True, description="the wheels' rolling radius follows their load (longitudinal load "
        "transfer from a_x, downforce from the speed) as the tire's effective rolling radius "
        "does; the coefficients below are derived from the car and its tire (false: one fixed "
        "radius, the paper's ECU)",
    )
    radius_per_load_rear: float = Field(
        0.0, description="relative change of a rear wheel's rolling radius per N of load "
        "beyond its static load (1/N; 0: the fixed radius)",
    )
    radius_per_load_front: float = Field(
        0.0, description="the same for a front wheel (1/N)"
    )
    front_radius_ratio: float = Field(
        1.0, gt=0.0, description="a front wheel's rolling radius over a rear one's, both at "
        "their static loads (-)",
    )
    load_per_ax: float = Field(
        0.0, ge=0.0, description="load moved onto each rear wheel, and off each front one, per "
        "m/s^2 of a_x: m h / (2 L) (kg)",
    )
    downforce_rear: float = Field(
        0.0, ge=0.0, description="downforce on each rear wheel per (m/s)^2 of speed (kg/m)"
    )
    downforce_front: float = Field(
        0.0, ge=0.0, description="downforce on each front wheel per (m/s)^2 of speed (kg/m)"
    )
    radius_per_speed2: float = Field(
        0.0, description="relative growth of the rolling radius per (m/s)^2 of speed beyond "
        "30 m/s, where wheel_radius holds (s^2/m^2)",
    )
    cornering_stiffness_rear: float = Field(
        0.0, ge=0.0, allow_inf_nan=False,
        description="the rear tires' cornering stiffness at their static load, both together "
        "(N/rad): the stability layer's sideslip estimate leaks toward the rear axle's steady "
        "state b r / v_x - m a_y a / (L C_r) instead of toward 0 (0: toward 0; "
        "derived from the tire for a car with more than one motor, whose shared speed "
        "estimate predicts with it)",
        json_schema_extra=HASH_NEUTRAL,
    )
    cornering_stiffness_load1: float = Field(
        0.0, allow_inf_nan=False,
        description="its change with the downforce on each rear wheel x (a share of the static "
        "wheel load, held beyond 2): C_r (1 + c_1 x + c_2 x^2), c_1 (-)",
        json_schema_extra=HASH_NEUTRAL,
    )
    cornering_stiffness_load2: float = Field(
        0.0, allow_inf_nan=False, description="the same, c_2 (-)",
        json_schema_extra=HASH_NEUTRAL,
    )

    @model_validator(mode="after")
    def _cornering_positive(self) -> ModelConfig:
        c1, c2 = self.cornering_stiffness_load1, self.cornering_stiffness_load2
        xs = [0.0, DOWNFORCE_SHARE_MAX] + ([-c1 / (2.0 * c2)] if c2 != 0.0 else [])
        low = min(1.0 + x * (c1 + x * c2) for x in xs if 0.0 <= x <= DOWNFORCE_SHARE_MAX)
        if low <= 0.0:
            raise ValueError(
                f"cornering_stiffness_load1/_load2: expected 1 + c_1 x + c_2 x^2 > 0 for x in "
                f"[0, {DOWNFORCE_SHARE_MAX:g}], got c_1 = {c1}, c_2 = {c2} (down to {low:.3g})")
        return self


class LimitsConfig(StrictModel):
    """Motor torque limits shared by every controller and by the driver pass-through."""

    torque_min: float = Field(-400.0, le=0.0, description="most negative (regen) torque (N m)")
    torque_max: float = Field(400.0, ge=0.0, description="largest drive torque (N m)")
    rate_max: float = Field(40000.0, gt=0.0, description="controller torque rate limit (N m/s)")
    power_max: float = Field(
        0.0, ge=0.0, description="motor drive power limit (W): the torque is kept within "
        "power_max / motor speed, as the inverter delivers (0: none)",
    )
    regen_power_max: float = Field(
        0.0, ge=0.0, description="motor regenerative power limit (W), as power_max (0: none)"
    )

    @model_validator(mode="after")
    def _range(self) -> LimitsConfig:
        if not self.torque_min < self.torque_max:
            raise ValueError(
                f"empty torque range: torque_min ({self.torque_min}) must be < torque_max "
                f"({self.torque_max})"
            )
        return self


class MPCConfig(StrictModel):
    """MPC weights and horizon (paper: P = Q = 250, R = 1, N = 1450)."""

    P: Weight = Field(PAPER_P, description="terminal weight on slip velocity (scalar or 2x2)")
    Q: Weight = Field(PAPER_Q, description="stage weight on slip velocity (scalar or 2x2)")
    R: float = Field(1.0, description="weight on the input rate (> 0)")
    N: int = Field(PAPER_N, ge=1, description="prediction horizon (samples)")
    weight_scaling: Literal["car", "none"] = Field(
        "car", description="'car': P and Q are stated for the default car's axle and scaled by "
        "(its wheel gain over this car's)^2, so the same weights give the same closed loop on "
        "any car (wheel gain: gear ratio x radius / 2 inertia); 'none': as given (the paper)",
    )
    low_speed_gain: float = Field(
        20.0, ge=0.0,
        description="below this speed the increment is scaled by it over the speed, at most "
        "low_speed_gain_max times: the tire pins the slip velocity at low speed (a torque "
        "step moves it in proportion to the speed), so the loop's slip-ratio gain stays the "
        "same down to a launch (m/s; 0: the paper's fixed gain)",
    )
    low_speed_gain_max: float = Field(
        3.0, ge=1.0, description="largest low-speed scaling of the tracking error (-)"
    )
    reference_preview: bool = Field(
        True, description="a reference ramp the supervisor plans (after a start or a flip) is "
        "known ahead: the MPC's first move is optimal for the ramp over its horizon, not for a "
        "reference held where it is (false: the paper's held reference)",
    )
    actuator_model: Literal["delay-lag", "none"] = Field(
        "delay-lag",
        description="prediction model of the actuator path: delay as shift states and the "
        "motor lag ('none': the paper's model, torque acts at once)",
    )

    @field_validator("P", "Q", mode="after")
    @classmethod
    def _psd(cls, v: Any, info: Any) -> Any:
        check_weight(info.field_name, v)
        return v

    @field_validator("R", mode="after")
    @classmethod
    def _pos(cls, v: float) -> float:
        check_weight("R", v, strict=True)
        return v


def _check_slip_range(cfg: Any) -> Any:
    """A slip search range ``kappa_min < kappa_max`` holding ``kappa_init`` (ESC and SMC)."""
    if not cfg.kappa_min < cfg.kappa_max:
        raise ValueError(
            f"empty slip range: kappa_min ({cfg.kappa_min}) must be < kappa_max ({cfg.kappa_max})"
        )
    if not cfg.kappa_min <= cfg.kappa_init <= cfg.kappa_max:
        raise ValueError(
            f"kappa_init ({cfg.kappa_init}) must lie in [kappa_min, kappa_max] = "
            f"[{cfg.kappa_min}, {cfg.kappa_max}]"
        )
    return cfg


class ESCConfig(StrictModel):
    """Extremum seeking of the optimal slip magnitude (paper section 'Extremum Seeking Control')."""

    frequency: float = Field(
        1.5, gt=0.0,
        description="perturbation frequency, also the high-pass bandwidth (Hz; paper: 1)",
    )
    amplitude: float = Field(
        0.005, ge=0.0,
        description="perturbation amplitude (slip fraction); with amplitude_ratio its floor",
    )
    amplitude_ratio: float = Field(
        0.16, ge=0.0, lt=1.0,
        description="perturbation amplitude as a share of the estimate, at least amplitude "
        "(-; 0.16: 0.5 % up to a 3.1 % estimate, 0.7 % at 4.4 %; 0: the fixed amplitude, as the "
        "paper)",
    )
    gain: float = Field(
        25.0, ge=0.0,
        description="integrator gain on xi (1/(s m/s^2)) where normalised_gain is 0; robust mode "
        "scales it up to gain_boost times while the gradient is consistent (paper scheme: 60, "
        "no boost)",
    )
    normalised_gain: float = Field(
        0.6, ge=0.0,
        description="robust mode: gain on the normalised gradient kappa dF/dkappa / F, the "
        "estimate's rate as a share of itself (1/s), so that it converges as fast on a soft or a "
        "stiff tire, on high or low grip; 0: the plain gain",
    )
    dither_bias: float = Field(
        0.45, ge=0.0, le=1.0,
        description="the perturbation is centred this share of amplitude^2 / estimate above the "
        "estimate: a sinusoidal perturbation moves the point where the demodulated gradient "
        "vanishes about a^2 / (2 kappa_opt) beyond the peak (-; 0: centred on it, as the paper)",
    )
    kappa_min: float = Field(0.01, ge=0.0, description="lower end of the slip search range (-)")
    kappa_max: float = Field(
        0.15, lt=SLIP_CLAMP, description="upper end of the slip search range (-)"
    )
    kappa_init: float = Field(0.03, description="initial estimate kappa_hat (-)")
    activation_delay: float = Field(1.0, ge=0.0, description="slip control active for (s)")
    ay_threshold: float = Field(1.0, ge=0.0, description="ESC off above this |a_y| (m/s^2)")
    brake_threshold: float = Field(0.0, ge=0.0, description="ESC off above this brake pedal (-)")
    symmetric_slip: bool = Field(
        True, description="estimate in ISO slip, converted per direction (paper: false)"
    )
    direction_coupling: float = Field(
        0.0, ge=0.0, le=1.0,
        description="share of a traction update applied to the braking estimate and vice versa "
        "once that direction has adapted for coupling_time (1: one shared estimate, as the "
        "paper; 0: independent estimates)",
    )
    coupling_time: float = Field(
        5.0, ge=0.0,
        description="a direction follows the other's updates fully until it has adapted this "
        "long itself, then its share falls to direction_coupling (s; 0: direction_coupling "
        "throughout)",
    )
    speed_slope_rate: float = Field(
        0.1, ge=0.0,
        description="share of each step near the optimum given to the estimate's slope over "
        "vehicle speed, which follows an optimum that moves with speed (load, downforce) (-; 0: "
        "one value for all speeds, as the paper)",
    )
    speed_reference: float = Field(
        40.0, gt=0.0, description="speed at which kappa_hat is the estimate's value (m/s)"
    )
    speed_scale: float = Field(
        20.0, gt=0.0, description="speed change of one unit of the slope (m/s)"
    )
    robust: bool = Field(
        True, description="gate, rate limit, bound fallback, trusted resume (paper: false)"
    )
    gate_slip: float = Field(
        2.5, gt=0.0,
        description="reject gradient samples while |H(kappa)| > gate_slip amplitude (-)",
    )
    gate_ax: float = Field(
        4.0, gt=0.0,
        description="reject gradient samples while |H(a_x)| > gate_ax x its running RMS (-)",
    )
    gate_ax_floor: float = Field(
        0.3, gt=0.0, description="smallest RMS of H(a_x) the gate assumes (m/s^2)"
    )
    gate_ax_time_constant: float = Field(
        2.0, gt=0.0, description="time constant of the running RMS of H(a_x) (s)"
    )
    reject_hold: float = Field(
        0.5, ge=0.0, description="gradient samples also rejected for this long after a gate (s)"
    )
    rate_max: float = Field(0.05, gt=0.0, description="largest rate of kappa_hat (1/s)")
    gain_boost: float = Field(
        3.0, ge=1.0,
        description="gain factor while the gradient is consistent (its running mean against "
        "its RMS over one perturbation period); 1 = the plain gain (-)",
    )
    bound_time: float = Field(
        0.5, gt=0.0, description="at a bound this long, the estimate falls back to kappa_init (s)"
    )

    @model_validator(mode="after")
    def _range(self) -> Any:
        return _check_slip_range(self)


class LateralConfig(StrictModel):
    """Piecewise-affine reduction of the slip reference with |a_y| (driver-adjustable).

    ``positions`` are optional rotary-switch settings ``(a_kappa, a_0)`` the driver can select.
    """

    a_kappa: float = Field(2.0, ge=0.0, description="|a_y| where the reduction starts (m/s^2)")
    a_0: float = Field(8.0, gt=0.0, description="|a_y| where the reference reaches 0 (m/s^2)")
    positions: tuple[tuple[float, float], ...] = Field(
        (), description="rotary-switch settings (a_kappa, a_0) the driver can select (m/s^2)"
    )

    @model_validator(mode="after")
    def _order(self) -> LateralConfig:
        pairs = [(self.a_kappa, self.a_0), *self.positions]
        for i, (ak, a0) in enumerate(pairs):
            where = "a_kappa/a_0" if i == 0 else f"positions[{i - 1}]"
            check_lateral_order(ak, a0, where)
        return self


class PIDConfig(StrictModel):
    """Baseline PID on the mean rear slip (paper's comparison, [will1998sliding])."""

    kp: float = Field(3000.0, ge=0.0, description="proportional gain (N m per unit slip)")
    ki: float = Field(60000.0, ge=0.0, description="integral gain (N m/s per unit slip)")
    kd: float = Field(10.0, ge=0.0, description="derivative gain (N m s per unit slip)")
    tau_d: float = Field(0.01, gt=0.0, description="derivative low-pass time constant (s)")
    t_track: float = Field(0.02, gt=0.0, description="anti-windup back-calculation time (s)")
    low_speed: float = Field(
        20.0, ge=0.0, description="below this speed the slips are scaled by v_x over it: the "
        "slip ratio's response to torque grows as 1 / v_x, so the loop gain stays that of this "
        "speed down to a launch (m/s; 0: the paper's fixed gains)",
    )


class SMCConfig(StrictModel):
    """Sliding-mode optimal-slip search (Drakunov et al., IEEE TCST 1995)."""

    U0: float = Field(0.1, gt=0.0, description="reference slip rate |d kappa/dt| (1/s)")
    alpha: float = Field(0.3, gt=0.0, description="spacing of the sliding surfaces (m/s^2)")
    rho_rate: float = Field(2.0, gt=0.0, description="ramp rate of rho (m/s^3)")
    kappa_min: float = Field(0.01, ge=0.0, description="lower end of the slip range (-)")
    kappa_max: float = Field(0.15, lt=SLIP_CLAMP, description="upper end of the slip range (-)")
    kappa_init: float = Field(0.03, description="estimate at the start of each event (-)")

    @model_validator(mode="after")
    def _range(self) -> Any:
        return _check_slip_range(self)


class SupervisorConfig(StrictModel):
    """Activation, arbitration with the driver and bad-input handling."""

    v_min: float = Field(0.3, ge=0.0, description="no slip control below this vx_est (m/s)")
    torque_deadband: float = Field(1.0, ge=0.0, description="|request| below this is neutral (N m)")
    hold_samples: int = Field(
        20, ge=0, description="samples the last torque is held on bad input before hand-back"
    )
    counter_torque: float = Field(
        150.0, ge=0.0,
        description="drive torque the slip controller may apply against the hydraulic brakes "
        "to keep the rear wheels from locking (N m; 0: the paper's rule)",
    )
    activation: Literal["predictive", "paper"] = Field(
        "predictive", description="'paper': on when a slip has crossed the reference; "
        "'predictive': also when the slip predicted over the loop delay does",
    )
    anticipation: float = Field(
        0.02, ge=0.0, description="horizon of the predicted slip (s): about delay + lag + 2 Ts"
    )
    anticipation_v_min: float = Field(
        5.0, ge=0.0, description="no predicted activation below this speed (m/s)"
    )
    handover_time: float = Field(
        0.1, ge=0.0, description="after a start, the output is held to the driver's request "
        "for this long instead of handing back (s)",
    )
    kappa_fixed: float = Field(
        0.044, ge=0.0, lt=SLIP_CLAMP,
        description="slip reference magnitude without an estimator (-)",
    )
    handover: Literal["controlled", "paper"] = Field(
        "controlled", description="'controlled': control is kept through a direction flip, and a "
        "request passes at once only up to the torque the road last carried in its direction, "
        "rising beyond at start_ramp; 'paper': a flip hands the torque back to the driver and "
        "the request passes at once",
    )
    road_memory_time: float = Field(
        0.3, gt=0.0, description="time constant of the torque the road carried under control, "
        "per direction, which caps the next start (s)",
    )
    road_memory_settle: float = Field(
        0.1, ge=0.0, description="after a start, the memory follows the torque after this (s)",
    )
    reference_ramp_time: float = Field(
        0.1, ge=0.0, description="after a start below the reference (a flip, a launch), the "
        "reference moves from the slip at the start to the estimate over this time (s)",
    )
    launch_slip_speed: float = Field(
        0.1, ge=0.0, description="in traction the reference asks for at least this slip speed "
        "(m/s): at walking pace a slip ratio is a few mm/s, and the tire's force builds with "
        "the slip travelled over its relaxation length (0: the slip ratio alone)",
    )
    launch_slip_max: float = Field(
        0.3, gt=0.0, lt=SLIP_CLAMP, description="largest slip that floor asks for (-)"
    )
    launch_slip_fade_speed: float = Field(
        0.0, ge=0.0, allow_inf_nan=False,
        description="that floor falls linearly to 0 at this speed (m/s): once the tire's "
        "deflection has caught up with its slip, a floor above the optimum drives the wheel "
        "past the peak of its force (0: the floor is held until the estimate exceeds it)",
        json_schema_extra=HASH_NEUTRAL,
    )
    road_prior: float = Field(
        0.5, gt=0.0, description="before control has held the road in a direction, a request "
        "passes at once up to the torque that drives the rear axle at this share of its static "
        "load (-)",
    )
    start_ramp: float = Field(
        2.0, gt=0.0, description="beyond what the road carried, a request rises at this many "
        "times torque_max per second (1/s)",
    )
    start_feed_forward: float = Field(
        0.0, ge=0.0, le=1.0, description="after a start below the reference (a flip, a return), "
        "while the slip is below it and the reference ramps, the torque is at least this share "
        "of what the road carried in that direction (within the request; 0: off, the default: "
        "0.8 lowers the cycles' slip RMS by 0.06-0.14 pp but moves a late braking event's "
        "optimal-slip error on a soft tire to 0.25 pp over seeds)",
    )


class StabilityConfig(StrictModel):
    """Stability layer: torque cap on oversteer, rear slip angle or rear slip beyond grip."""

    enabled: bool = Field(True, description="layer on (false: the paper's scheme alone)")
    understeer_gradient: float = Field(
        0.0015, ge=0.0,
        description="K_us of the yaw-rate reference (rad per m/s^2): more understeer than the "
        "car's own (0.00012 in step-steer), so the layer acts before the car rotates off its path",
    )
    v_min: float = Field(5.0, gt=0.0, description="layer inactive below this vx_est (m/s)")
    sideslip_time_constant: float = Field(
        1.0, gt=0.0, description="leak of the kinematic sideslip integrator (s)"
    )
    yaw_response_time_constant: float = Field(
        0.2, gt=0.0, description="first-order lag of the yaw-rate reference (s)"
    )
    yaw_rate_tolerance: float = Field(
        0.06, gt=0.0, description="oversteer yaw rate above the reference tolerated (rad/s)"
    )
    rear_slip_angle_max: float = Field(
        0.07, gt=0.0, description="rear-axle slip angle tolerated (rad)"
    )
    rear_slip_max: float = Field(
        0.2, gt=0.0, description="rear longitudinal slip magnitude tolerated (-)"
    )
    cut_gain: float = Field(
        2.0, gt=0.0, description="torque fraction removed per unit of normalised excess (-)"
    )
    recover_rate: float = Field(
        2.0, gt=0.0, description="rate at which the torque cap is given back (1/s)"
    )
    path_yaw_check: bool = Field(
        True, description="also count the yaw rate beyond the path's, |r| - |a_y|/v_x, as "
        "oversteer (on low grip the steering's reference lies above what the grip allows)",
    )


class EstimatorConfig(StrictModel):
    """Vehicle-speed estimator: Kalman filter of a_x and the plausible wheel speeds."""

    enabled: bool = Field(
        True, description="estimate vx (false: the front-wheel speed, as the paper)"
    )
    accel_noise: float = Field(
        0.3, gt=0.0, description="process noise: a_x error incl. model terms (m/s^2)"
    )
    wheel_noise: float = Field(0.02, gt=0.0, description="wheel road-speed noise (m/s)")
    free_torque: float = Field(
        20.0, ge=0.0, description="rear wheels trusted below this |motor torque| (N m)"
    )
    gate: float = Field(4.0, gt=0.0, description="innovation gate (standard deviations)")
    gate_tolerance: float = Field(
        0.02, ge=0.0, description="innovation gate, relative part (fraction of vx)"
    )
    recover_time: float = Field(
        0.2, gt=0.0, description="every usable wheel rejected this long: restart from them (s)"
    )
    driven_wheels: Literal["rear", "all"] = Field(
        "rear", description="which wheels a motor can drive: \"rear\" (the front wheels roll "
        "free and carry the speed) or \"all\" (no wheel is free under torque: the least "
        "slipping wheel bounds the integrated a_x); \"all\" for a car whose motors drive the "
        "front wheels too",
        json_schema_extra=HASH_NEUTRAL,
    )
    settle_time: float = Field(
        0.1, ge=0.0, description="every wheel driven: after the torque's direction changes, "
        "the wheels bound the speed only after this long (s; their slip turns with the "
        "driveline)",
        json_schema_extra=HASH_NEUTRAL,
    )
    bound_time: float = Field(
        0.05, ge=0.0, le=1.0, allow_inf_nan=False,
        description="every wheel driven: an axle bounds the speed only once it has read beyond "
        "the estimate this long (s): a wheel's torsional rebound after a lock or a spin "
        "crosses the car's speed for a few hundredths of a second",
        json_schema_extra=HASH_NEUTRAL,
    )
    ground_speed: bool = Field(
        False, description="the car has a ground-speed sensor (its ECU input is fused while "
        "finite), from the car",
        json_schema_extra=HASH_NEUTRAL,
    )
    ground_speed_noise: float = Field(
        0.02, ge=0.0, description="ground-speed sensor noise the filter assumes (m/s; the "
        "sensor is fused while its input is finite), from the car",
        json_schema_extra=HASH_NEUTRAL,
    )
    ground_speed_delay: float = Field(
        0.0, ge=0.0, description="ground-speed sensor delay the filter extrapolates over with "
        "a_x (s), from the car",
        json_schema_extra=HASH_NEUTRAL,
    )


class PlausibilityConfig(StrictModel):
    """Input plausibility: a finite value beyond these takes the bad-input path as NaN does
    (the wheel limits are derived from the car; :mod:`wheelslip.control.plausible`)."""

    enabled: bool = Field(True, description="check every input's range and the wheels' rate")
    wheel_speed_max: float = Field(
        700.0, gt=0.0, description="largest wheel speed (rad/s): 1.5 x the motor's top speed "
        "at the wheels, from the car",
    )
    wheel_accel_max: float = Field(
        5000.0, gt=0.0, description="largest wheel acceleration (rad/s^2): 1.5 x what the "
        "motor, its brake and the tire at friction 1.5 under the car's whole weight can give a "
        "wheel, from the car",
    )
    accel_max: float = Field(
        3.0 * 9.81, gt=0.0, description="largest |a_x| and |a_y| (m/s^2): 3 g"
    )
    yaw_rate_max: float = Field(
        5.0, gt=0.0, description="largest |yaw rate| (rad/s), a car gyro's range (~290 deg/s)"
    )
    steering_max: float = Field(1.0, gt=0.0, description="largest |road-wheel angle| (rad)")


class DiagnosisConfig(StrictModel):
    """Sensor fault detection and diagnosis: cross-checks, the latched ``fault_code`` and the
    degraded modes (:mod:`wheelslip.control.diagnosis`, docs/faults.md). The tracks and the wheel
    acceleration limit are derived from the car."""

    enabled: bool = Field(True, description="run the checks (false: fault_code stays 0)")
    v_min: float = Field(5.0, gt=0.0, description="the checks run above this speed (m/s)")
    track_front: float = Field(1.6, gt=0.0, description="front track (m), from the car")
    track_rear: float = Field(1.6, gt=0.0, description="rear track (m), from the car")
    load_per_ay_front: float = Field(
        0.0, ge=0.0, description="load moved onto the outer front wheel per m/s^2 of a_y "
        "(kg; with model.radius_per_load_front its radius change), from the car")
    load_per_ay_rear: float = Field(
        0.0, ge=0.0, description="the same on the rear axle (kg), from the car")
    wheel_accel_max: float = Field(
        6000.0, gt=0.0, description="largest wheel acceleration (rad/s^2): 1.2 x the most any "
        "one of the motor (on one wheel), regen and brake together, or the tire alone can give "
        "a wheel, from the car; a jump beyond it in a sample is no wheel's")
    confirm_time: float = Field(
        0.03, gt=0.0, le=1.0, description="a check must fail this long to latch its bit (s)")
    recover_time: float = Field(
        0.02, gt=0.0, le=1.0, description="a wheel that jumped beyond its step limit and has "
        "not jumped back within this is a step fault (s)")
    erratic_jumps: int = Field(
        3, ge=2, le=1000, description="jumps beyond the step limit (leaky count) that make a "
        "wheel erratic (a single spike is 2)")
    erratic_time: float = Field(
        0.2, gt=0.0, le=10.0, description="one jump leaks out of the count in this time (s)")
    stuck_speed_change: float = Field(
        0.15, gt=0.0, description="a wheel repeating its value exactly while the speed "
        "estimate moves by this is stuck (m/s; above the wheel sensor's quantum x radius)")
    ratio_tolerance: float = Field(
        0.01, gt=0.0, lt=0.5, description="a free wheel below every other by this share of "
        "the speed (plus speed_tolerance) reads low (-)")
    speed_tolerance: float = Field(
        0.15, ge=0.0, description="the absolute part of that tolerance (m/s)")
    free_time: float = Field(
        0.3, ge=0.0, le=10.0, description="a wheel counts as free (nothing brakes or drives it) "
        "this long after the brake, regen or drive torque ended (s): a wheel spinning up after "
        "a lock is not yet free")
    ax_free_time: float = Field(
        1.0, ge=0.0, le=10.0, description="the a_x check runs this long after a hydraulic "
        "braking ended (s): front wheels spinning up after a lock on a low-grip road accelerate "
        "faster than the car for up to ~1 s")
    ax_offset_max: float = Field(
        1.2, gt=0.0, description="a_x offset tolerated (m/s^2): ~12 % of grade, which a road "
        "may have and a_x cannot be told from")
    front_jump: float = Field(
        0.1, gt=0.0, description="the front wheels' changes in one sample apart by this (m/s): "
        "one of them stepped, and the a_x observer, which takes their mean as the truth, starts "
        "again (a step of the mean by s moves its offset estimate by ~ax_bandwidth s / e)")
    ax_bandwidth: float = Field(
        40.0, gt=0.0, le=200.0, description="the a_x observer's bandwidth (rad/s)")
    check_time: float = Field(
        0.02, gt=0.0, le=1.0, description="lag of the yaw-rate and a_y residuals (s)")
    yaw_rate_tolerance: float = Field(
        0.05, gt=0.0, description="yaw rate against the wheels and a_y / v (rad/s)")
    yaw_rate_relative: float = Field(
        0.15, ge=0.0, lt=1.0, description="plus this share of |yaw rate| (-)")
    ay_tolerance: float = Field(
        1.5, gt=0.0, description="|a_y - r v| tolerated on a straight (m/s^2)")
    straight_steering: float = Field(
        0.01, gt=0.0, description="|steering| of a straight (rad)")
    straight_yaw_rate: float = Field(
        0.03, gt=0.0, description="|yaw rate| of a straight (rad/s)")
    yaw_response_time: float = Field(
        0.2, gt=0.0, description="lag of the steering's yaw rate in the steering check (s)")
    steering_margin: float = Field(
        0.8, gt=0.0, lt=1.0, description="the steering is wrong when a neutral car at the "
        "(lagged) steering would yaw less than 1 - this share of the yaw rate (-): 0.8, five "
        "times; split friction doubles the yaw rate of a gentle corner")
    steering_yaw_rate_min: float = Field(
        0.05, gt=0.0, description="the steering check's least |yaw rate| (rad/s)")
    slide_tolerance: float = Field(
        1.5, gt=0.0, description="|a_y - r v| above which the car slides (m/s^2)")
    steering_min: float = Field(
        0.03, gt=0.0, description="a steady steering angle beyond this with neither yaw nor "
        "a_y is a steering fault (rad)")
    ay_small: float = Field(
        0.5, gt=0.0, description="'neither yaw nor a_y': |a_y| and |r| v below this (m/s^2), "
        "under the lowest grip a road has (0.1 g)")
    degraded_cap: float = Field(
        0.5, ge=0.0, le=1.0, description="torque cap of the stability layer with a yaw-rate, "
        "a_y or steering fault (share of the limits)")
    fallback_torque: float = Field(
        0.3, ge=0.0, lt=1.0, description="the torque-limited fallback's share of the limits "
        "(two sensors or more failed)")
    fallback_time: float = Field(
        0.5, gt=0.0, le=10.0, description="the fallback ramps down over this (s)")
    step_min: float = Field(
        1.5, gt=0.0, description="a wheel stepping by this in one sample with its acceleration "
        "the same before and after (an offset's or a gain's onset) has failed (rad/s): above "
        "what the wheel-speed noise makes of that pattern (7 sigma at 0.1 rad/s)",
        json_schema_extra=HASH_NEUTRAL)
    noise_min: float = Field(
        1.4, gt=0.0, description="a wheel whose second difference's RMS over noise_time "
        "exceeds this, and twice its axle partner's, is noisy (rad/s): a spin-up or a rough "
        "road moves both wheels of an axle, a sensor's noise one",
        json_schema_extra=HASH_NEUTRAL)
    noise_time: float = Field(
        0.05, gt=0.0, le=1.0, description="the noise check's averaging time constant (s)",
        json_schema_extra=HASH_NEUTRAL)
    drag: float = Field(
        0.6, ge=0.0, description="the car's aerodynamic drag per (m/s)^2, rho Cd A / 2 "
        "(N s^2/m^2), for the torque check; from the car",
        json_schema_extra=HASH_NEUTRAL)
    rolling_resistance: float = Field(
        0.012, ge=0.0, lt=0.2, description="rolling resistance of the four tires and the "
        "bearings, share of the car's weight (-), for the torque check",
        json_schema_extra=HASH_NEUTRAL)
    efficiency: float = Field(
        0.97, gt=0.0, le=1.0, description="the driveline's efficiency (-), for the torque "
        "check; from the car",
        json_schema_extra=HASH_NEUTRAL)
    torque_tolerance: float = Field(
        0.06, gt=0.0, description="torque check: the wheels' torque inferred from a_x and the "
        "rear wheels' acceleration may differ from the command's by this share of the peak "
        "drive torque (-) ...",
        json_schema_extra=HASH_NEUTRAL)
    torque_relative: float = Field(
        0.1, ge=0.0, lt=1.0, description="... plus this share of the command's (mass, radius "
        "and efficiency errors) ...",
        json_schema_extra=HASH_NEUTRAL)
    torque_dynamic: float = Field(
        3.0, ge=0.0, description="... plus this many times its change per sample (the "
        "driveline's wind-up in a torque step), each filtered over torque_filter_time (-)",
        json_schema_extra=HASH_NEUTRAL)
    torque_filter_time: float = Field(
        0.02, gt=0.0, le=1.0, description="the torque check's filter time constant (s)",
        json_schema_extra=HASH_NEUTRAL)
    torque_confirm_time: float = Field(
        0.04, gt=0.0, le=1.0, description="the torque check must fail this long (s): longer "
        "than an a_x offset takes to show in the a_x observer's (its residual then is a_x's)",
        json_schema_extra=HASH_NEUTRAL)


class SplitConfig(StrictModel):
    """``[controller.split]``: a multi-motor car's driver request shared between the axles
    (:mod:`wheelslip.control.multi`); a one-motor car has nothing to share."""

    front_drive: float | None = Field(
        None, ge=0.0, le=1.0, allow_inf_nan=False, json_schema_extra=HASH_NEUTRAL,
        description="the front axle's share of the wheel torque in drive (-; none: its motors' "
        "share of the car's drive capacity)")
    front_regen: float | None = Field(
        None, ge=0.0, le=1.0, allow_inf_nan=False, json_schema_extra=HASH_NEUTRAL,
        description="the same under regen (-; none: by the motors' regen capacity)")
    yaw_limit: bool = Field(
        True, json_schema_extra=HASH_NEUTRAL,
        description="hold the yaw moment of an axle's two wheel motors when the car turns off "
        "the steering's yaw-rate reference the way their torque difference turns it (on split "
        "friction it holds the high side below its optimum; off: the car leaves its lane; "
        "docs/controllers.md)")
    yaw_rate_tolerance: float = Field(
        0.05, gt=0.0, le=1.0, allow_inf_nan=False, json_schema_extra=HASH_NEUTRAL,
        description="yaw-rate error tolerated before the moment is held (rad/s)")
    yaw_rate_band: float = Field(
        0.3, gt=0.0, le=1.0, allow_inf_nan=False, json_schema_extra=HASH_NEUTRAL,
        description="further error over which the stronger side's request comes down to the "
        "weaker side's command (rad/s)")


class ControllerConfig(StrictModel):
    """All controller parameters, one section per block of the stack."""

    model: ModelConfig = ModelConfig()
    limits: LimitsConfig = LimitsConfig()
    mpc: MPCConfig = MPCConfig()
    esc: ESCConfig = ESCConfig()
    lateral: LateralConfig = LateralConfig()
    pid: PIDConfig = PIDConfig()
    smc: SMCConfig = SMCConfig()
    supervisor: SupervisorConfig = SupervisorConfig()
    stability: StabilityConfig = StabilityConfig()
    estimator: EstimatorConfig = EstimatorConfig()
    plausibility: PlausibilityConfig = PlausibilityConfig()
    diagnosis: DiagnosisConfig = DiagnosisConfig()
    split: SplitConfig = Field(SplitConfig(), json_schema_extra=HASH_NEUTRAL)


def controller_config(data: dict[str, Any] | None = None, source: str = "") -> ControllerConfig:
    """Validate a (possibly partial) dict into a ControllerConfig; ConfigError names the field."""
    return validate(ControllerConfig, data or {}, source)


def update_config(cfg: ControllerConfig, changes: dict[str, Any]) -> ControllerConfig:
    """``cfg`` with nested ``changes`` merged in and validated, e.g. ``{"mpc": {"N": 500}}``."""
    return validate(ControllerConfig, deep_merge(cfg.model_dump(), changes), "controller")
