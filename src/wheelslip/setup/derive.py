"""Controller defaults that follow the car: what depends on the vehicle and the tire is derived
from the configuration, not fixed for the default car.

:func:`derived_controller_values` lists each derived controller field with its value and the
reason; :func:`~wheelslip.setup.resolve.controller_config_for` puts them
between the package defaults and what the user (or the manoeuvre) set, so an explicit value
always wins. ``wheelslip check-config CAR.toml`` prints the list.

The tire's optimal slip scales with the road's friction (Magic Formula: the peak's position moves
with ``1/mu`` at a fixed slip stiffness), so the estimators start from the optimum on a reference
road of :data:`REFERENCE_MU`, the paper's test road: a start on the low side of the optimum on any
drier road, and the extremum seeking finds the rest.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control.config import ControllerConfig
from ..control.mpc import REFERENCE_AXLE, wheel_gain
from ..control.speed import RADIUS_SPEED
from ..rules import DOWNFORCE_SHARE_MAX
from ..tire.optimal import optimal_slip
from ..vehicle.layout import M_TMAX, N_MOTOR, OFF_MOTOR
from ..vehicle.params import GRAVITY

#: Road friction factor at which the estimators' start values are the tire's optimum (-).
REFERENCE_MU = 0.6
#: Drive torque the slip controller may set against the hydraulic brakes, per N m of motor peak.
COUNTER_TORQUE_SHARE = 0.3
#: Motor torque below which the rear wheels count as free rolling for the speed estimator, per
#: N m of motor peak.
FREE_TORQUE_SHARE = 0.04
#: The steady corner in which the car's own understeer gradient is measured: speed (m/s),
#: lateral acceleration (m/s^2) and length (s), on a road of friction factor 1.
UNDERSTEER_SPEED, UNDERSTEER_AY, UNDERSTEER_TIME = 30.0, 2.0, 3.0
#: The measured gradient is kept within this range (rad s^2/m): a neutral car up to a strongly
#: understeering one.
UNDERSTEER_RANGE = (0.0, 0.01)


@dataclass(frozen=True)
class Derived:
    """One controller field derived from the car: dotted path in ``[controller]``, value, why."""

    path: str
    value: float | bool | str
    why: str


def static_rear_wheel_load(vehicle) -> float:
    """Static load of one rear wheel (N)."""
    b = vehicle.body
    return 0.5 * b.mass * GRAVITY * b.cg_to_front / b.wheelbase


def effective_wheel_inertia(vehicle) -> float:
    """The paper's I_xx: one rear wheel plus half the motor and carrier inertia reflected to it
    (both wheels turning together share the driveline), kg m^2."""
    g = vehicle.driveline.gear_ratio
    return vehicle.wheels.inertia_rear + 0.5 * (
        vehicle.motor.inertia * g * g + vehicle.driveline.carrier_inertia)


#: The fields taken from the tire's optimal slip, and the one measured in a steady corner.
OPTIMUM_FIELDS = ("esc.kappa_init", "smc.kappa_init", "supervisor.kappa_fixed")
UNDERSTEER_FIELD = "stability.understeer_gradient"


def derived_controller_values(cfg, tire=None, skip=frozenset()) -> list[Derived]:
    """The controller fields that follow the car and the tire of ``cfg`` (a
    :class:`~wheelslip.setup.config.Config`); ``tire``: its tire if already made. The dotted
    paths in ``skip`` (fields set in the configuration, which win anyway) are left out, and the
    optimal slip and the steady corner are computed only for a field that needs them."""
    v = cfg.vehicle
    out = []
    if not set(OPTIMUM_FIELDS) <= set(skip):
        tire = tire if tire is not None else cfg.make_tire()
        fz = static_rear_wheel_load(v)
        opt = optimal_slip(tire, fz, mu=REFERENCE_MU)
        k_paper = float(opt.kappa_paper)
        esc, smc = cfg.controller.esc, cfg.controller.smc  # the search ranges in use
        where = (f"the tire's optimal slip at the rear static load ({fz:.0f} N) on a mu "
                 f"{REFERENCE_MU} road")
        out += [
            Derived("esc.kappa_init", _inside(float(opt.kappa_iso), esc.kappa_min, esc.kappa_max),
                    f"ISO slip: {where}"),
            Derived("smc.kappa_init", _inside(k_paper, smc.kappa_min, smc.kappa_max),
                    f"paper slip: {where}"),
            Derived("supervisor.kappa_fixed", k_paper, f"paper slip: {where}"),
        ]
    if UNDERSTEER_FIELD not in skip:
        tire = tire if tire is not None else cfg.make_tire()
        out.append(Derived(UNDERSTEER_FIELD, *understeer_gradient(cfg, tire)))
    if cfg.controller.model.load_radius and not set(RADIUS_FIELDS) <= set(skip):
        tire = tire if tire is not None else cfg.make_tire()
        out += radius_model(v, tire)
    out += ground_speed_sensor(v)
    out += [d for d in plausibility_limits(v) if d.path not in skip]
    out += [d for d in diagnosis_limits(v) if d.path not in skip]
    peak = max(v.motor.torque_max, v.motor.regen_torque_max)
    b_ref = wheel_gain(*REFERENCE_AXLE)
    b = wheel_gain(v.driveline.gear_ratio, effective_wheel_inertia(v), v.sensors.wheel_radius)
    pid = ControllerConfig.model_fields["pid"].default
    out += [
        Derived("supervisor.counter_torque", COUNTER_TORQUE_SHARE * v.motor.torque_max,
                f"{COUNTER_TORQUE_SHARE:g} x the motor's peak torque"),
        Derived("estimator.free_torque", FREE_TORQUE_SHARE * peak,
                f"{FREE_TORQUE_SHARE:g} x the motor's peak torque"),
        *(Derived(f"pid.{k}", getattr(pid, k) * b_ref / b,
                  f"the default gain x the reference axle's wheel gain over this car's "
                  f"({b_ref:.4g} / {b:.4g} m/s^2 per N m)") for k in ("kp", "ki", "kd")),
    ]
    return [d for d in out if d.path not in skip]


#: The speed estimator's fields that follow the car's ground-speed sensor.
GROUND_SPEED_FIELDS = ("estimator.ground_speed", "estimator.ground_speed_noise",
                       "estimator.ground_speed_delay")


def ground_speed_sensor(vehicle) -> list[Derived]:
    """The estimator's ground-speed sensor fields from ``[vehicle.sensors]`` when the car has
    one (none otherwise: the estimator's defaults, no sensor). ``estimator.driven_wheels``
    ("all" for a drivetrain that drives the front wheels too) belongs in this list the same way
    once the car's configuration says which wheels its motors drive."""
    s = vehicle.sensors
    if not s.ground_speed:
        return []
    why = "the car's ground-speed sensor ([vehicle.sensors])"
    return [Derived("estimator.ground_speed", True, why),
            Derived("estimator.ground_speed_noise", s.ground_speed_noise, why),
            Derived("estimator.ground_speed_delay", s.ground_speed_delay, why)]


#: The ECU's rolling-radius model (:func:`radius_model`).
RADIUS_FIELDS = ("model.radius_per_load_rear", "model.radius_per_load_front",
                 "model.front_radius_ratio", "model.load_per_ax", "model.downforce_rear",
                 "model.downforce_front", "model.radius_per_speed2")
#: The load step of the central difference of the radius' slope (N), and the speeds between
#: which its growth with speed is read (m/s).
RADIUS_LOAD_STEP, RADIUS_SPEEDS = 100.0, (20.0, 40.0)


def static_front_wheel_load(vehicle) -> float:
    """Static load of one front wheel (N)."""
    b = vehicle.body
    return 0.5 * b.mass * GRAVITY * b.cg_to_rear / b.wheelbase


def radius_model(vehicle, tire) -> list[Derived]:
    """How the wheels' rolling radius follows their load, for the ECU: the tire's effective
    rolling radius (at :data:`RADIUS_SPEED`) at each axle's static load and its slope there,
    the longitudinal load transfer ``m h / (2 L)`` and the downforce per wheel."""
    b, ae = vehicle.body, vehicle.aero
    r_ecu = vehicle.sensors.wheel_radius

    def re(fz: float, v: float = RADIUS_SPEED) -> float:
        return float(tire.effective_rolling_radius(fz, v / r_ecu))

    def per_load(fz: float) -> float:
        return (re(fz + RADIUS_LOAD_STEP) - re(fz - RADIUS_LOAD_STEP)) / (
            2.0 * RADIUS_LOAD_STEP * re(fz))

    fr, ff = static_rear_wheel_load(vehicle), static_front_wheel_load(vehicle)
    v0, v1 = RADIUS_SPEEDS
    aero = 0.25 * ae.air_density * ae.downforce_area  # per wheel if an axle took it all, kg/m
    tire_at = f"the tire's effective rolling radius at {RADIUS_SPEED:g} m/s"
    return [
        Derived("model.radius_per_load_rear", per_load(fr),
                f"slope of {tire_at} at the rear static load ({fr:.0f} N), relative"),
        Derived("model.radius_per_load_front", per_load(ff),
                f"slope of {tire_at} at the front static load ({ff:.0f} N), relative"),
        Derived("model.front_radius_ratio", re(ff) / re(fr),
                f"{tire_at}: front ({ff:.0f} N) over rear ({fr:.0f} N) static load"),
        Derived("model.load_per_ax", b.mass * b.cg_height / (2.0 * b.wheelbase),
                "m h / (2 L): the load moved per wheel per m/s^2 of a_x"),
        Derived("model.downforce_rear", aero * (1.0 - ae.balance_front),
                "rho Cl A (1 - aero balance) / 4: rear downforce per wheel per (m/s)^2"),
        Derived("model.downforce_front", aero * ae.balance_front,
                "rho Cl A x aero balance / 4: front downforce per wheel per (m/s)^2"),
        Derived("model.radius_per_speed2", (re(fr, v1) / re(fr, v0) - 1.0) / (v1 * v1 - v0 * v0),
                f"{tire_at}'s growth with speed between {v0:g} and {v1:g} m/s at the rear "
                "static load, relative"),
    ]


#: The fields of :func:`cornering_model` (set by the user, none is derived).
CORNERING_FIELDS = frozenset({"cornering_stiffness_rear", "cornering_stiffness_load1",
                              "cornering_stiffness_load2"})


def cornering_model(vehicle, tire) -> list[Derived]:
    """The rear tires' cornering stiffness (both, N/rad) at their static load ``F_z0``, and its
    change with each rear wheel's downforce ``x F_z0``, ``1 + c_1 x + c_2 x^2`` through the
    tire's at ``x`` = 1 and :data:`~wheelslip.rules.DOWNFORCE_SHARE_MAX` (held
    beyond; within 3 % of the tire's below): the steady-state sideslip the stability layer's
    estimate leaks toward (``model.cornering_stiffness_*``)."""
    fz = static_rear_wheel_load(vehicle)

    def ky(load: float) -> float:  # N/rad per tire, from +-1 mrad of slip angle
        f = tire.forces(np.full(2, load), np.zeros(2), np.array([1e-3, -1e-3]))
        return abs(float(f.fy[0] - f.fy[1])) / 2e-3

    k0, top = ky(fz), DOWNFORCE_SHARE_MAX
    y1, y2 = ky(2.0 * fz) / k0 - 1.0, ky((1.0 + top) * fz) / k0 - 1.0
    c2 = (y2 / top - y1) / (top - 1.0)
    why = f"the tire's cornering stiffness at the rear static load ({fz:.0f} N)"
    fit = f"{why}, relative, through its values at 1 and {top:g} times that load added"
    return [Derived("model.cornering_stiffness_rear", 2.0 * k0, f"both rear tires: {why}"),
            Derived("model.cornering_stiffness_load1", y1 - c2, fit),
            Derived("model.cornering_stiffness_load2", c2, fit)]


#: Margin of the plausibility limits over what the car can do (-), the friction factor and the
#: share of the car's weight on one wheel they allow for (-).
PLAUSIBLE_MARGIN, PLAUSIBLE_MU, PLAUSIBLE_LOAD_SHARE = 1.5, 1.5, 1.0


def plausibility_limits(vehicle) -> list[Derived]:
    """The wheels' plausible speed and acceleration: the motor's top speed at the wheels, and the
    fastest a wheel's torques can spin it up or down (the whole motor torque on one wheel, its
    share of the hydraulic brake, and the tire's force at friction PLAUSIBLE_MU under
    PLAUSIBLE_LOAD_SHARE times the car's weight), each with PLAUSIBLE_MARGIN."""
    m, g, br, wh = vehicle.motor, vehicle.driveline.gear_ratio, vehicle.brakes, vehicle.wheels
    r = vehicle.sensors.wheel_radius
    tire = PLAUSIBLE_MU * PLAUSIBLE_LOAD_SHARE * vehicle.body.mass * GRAVITY * r
    motor = max(m.torque_max, m.regen_torque_max) * g
    rear = (motor + 0.5 * br.torque_max * (1.0 - br.balance_front) + tire) / wh.inertia_rear
    front = (0.5 * br.torque_max * br.balance_front + tire) / wh.inertia_front
    return [
        Derived("plausibility.wheel_speed_max", PLAUSIBLE_MARGIN * m.speed_max / g,
                f"{PLAUSIBLE_MARGIN:g} x the motor's top speed at the wheels"),
        Derived("plausibility.wheel_accel_max", PLAUSIBLE_MARGIN * max(rear, front),
                f"{PLAUSIBLE_MARGIN:g} x the fastest a wheel's torques spin it (motor on one "
                f"wheel, its brake, the tire at mu {PLAUSIBLE_MU:g} under "
                f"{PLAUSIBLE_LOAD_SHARE:g} x the car's weight)"),
    ]


#: Margin of the fault checks' wheel acceleration over what the car can do (-).
DIAGNOSIS_MARGIN = 1.2


def diagnosis_limits(vehicle) -> list[Derived]:
    """The tracks the fault checks move the wheel speeds to the car's centre line with, and the
    fastest a wheel can change its speed: the most of the motor's torque on one wheel, regen and
    its brake share together, or the tire alone (at friction PLAUSIBLE_MU under its axle's
    static load) spinning it up after a lock, with DIAGNOSIS_MARGIN (the torques oppose the
    tire's force, so they do not add up)."""
    b, m, g, br, wh = (vehicle.body, vehicle.motor, vehicle.driveline.gear_ratio,
                       vehicle.brakes, vehicle.wheels)
    r = vehicle.sensors.wheel_radius
    w = b.mass * GRAVITY
    front_load = w * (b.wheelbase - b.cg_to_front) / b.wheelbase
    rear_load = w - front_load
    rear = max(m.torque_max * g, m.regen_torque_max * g
               + 0.5 * br.torque_max * (1.0 - br.balance_front),
               PLAUSIBLE_MU * rear_load * r) / wh.inertia_rear
    front = max(0.5 * br.torque_max * br.balance_front,
                PLAUSIBLE_MU * front_load * r) / wh.inertia_front
    share = b.roll_stiffness_front
    return [Derived("diagnosis.track_front", b.track_front, "the car's front track"),
            Derived("diagnosis.track_rear", b.track_rear, "the car's rear track"),
            Derived("diagnosis.load_per_ay_front", b.mass * b.cg_height * share / b.track_front,
                    "m h x the front share of the lateral load transfer / t_f"),
            Derived("diagnosis.load_per_ay_rear",
                    b.mass * b.cg_height * (1.0 - share) / b.track_rear,
                    "m h x the rear share of the lateral load transfer / t_r"),
            Derived("diagnosis.wheel_accel_max", DIAGNOSIS_MARGIN * max(rear, front),
                    f"{DIAGNOSIS_MARGIN:g} x the fastest one of the motor (on one wheel), regen "
                    f"and brake, or the tire (mu {PLAUSIBLE_MU:g}, its axle's load) spins a "
                    "wheel"),
            Derived("diagnosis.drag", 0.5 * vehicle.aero.air_density * vehicle.aero.drag_area,
                    "rho Cd A / 2: the car's drag per (m/s)^2"),
            Derived("diagnosis.efficiency", vehicle.driveline.efficiency,
                    "the driveline's efficiency")]


def set_paths(*sections: dict[str, Any]) -> frozenset[str]:
    """The dotted ``[controller]`` paths that nested dicts such as ``model_dump(exclude_unset=
    True)`` set."""
    return frozenset(f"{s}.{k}" for sec in sections for s, fields in sec.items() for k in fields)


#: A derived start value keeps this share of the search range from either end (a prior at a
#: bound would be where the fallback of an estimate stuck at the bound returns it).
RANGE_MARGIN = 0.1


def _inside(k: float, lo: float, hi: float) -> float:
    """``k`` within ``[lo, hi]`` less :data:`RANGE_MARGIN` of its width at each end."""
    m = RANGE_MARGIN * (hi - lo)
    return min(max(k, lo + m), hi - m)


def derived_overrides(cfg, tire=None, skip=frozenset()) -> dict[str, Any]:
    """:func:`derived_controller_values` as a nested ``[controller]`` dict."""
    return nested(derived_controller_values(cfg, tire, skip))


def nested(derived: Iterable[Derived]) -> dict[str, Any]:
    """``derived`` values as a nested ``[controller]`` dict, ``{"model": {"mass": ...}}``."""
    out: dict[str, Any] = {}
    for d in derived:
        section, key = d.path.split(".")
        out.setdefault(section, {})[key] = d.value
    return out


def understeer_gradient(cfg, tire) -> tuple[float, str]:
    """The car's own understeer gradient (rad s^2/m) and how it was found: measured in a steady
    corner of the simulated car (:data:`UNDERSTEER_SPEED`, :data:`UNDERSTEER_AY`, road friction
    1, a PI driver holding the speed), ``K = (v delta / r - L) / v^2``. A bicycle model from the
    tires' cornering stiffness misses what decides it here (the LSD's locking moment, the
    downforce balance, load transfer), so the car's own model is asked."""
    key = (cfg.vehicle.model_dump_json(), tire.packed.tobytes())
    default = ControllerConfig.model_fields["stability"].default.understeer_gradient
    k = _measured_understeer(key, cfg, tire)
    lo, hi = UNDERSTEER_RANGE
    if not math.isfinite(k):  # (the car's own runs will say why, e.g. a diverging plant)
        return default, "the package default: the steady corner could not be simulated"
    kept = min(max(k, lo), hi)
    why = (f"the car's own, measured in a steady {UNDERSTEER_AY:g} m/s^2 corner at "
           f"{UNDERSTEER_SPEED:g} m/s on mu 1 ({k:.3g}")
    return kept, why + (f", kept within {lo:g}..{hi:g})" if kept != k else ")")


_cache: dict[Any, float] = {}


def _measured_understeer(key, cfg, tire) -> float:
    """The measurement of :func:`understeer_gradient`, once per car and tire in a process: the
    plant alone, stepped at the ECU period with a PI on the true speed for the torque (a few ms
    of compiled plant steps)."""
    if key in _cache:
        return _cache[key]
    from ..signals import PlantInput
    from ..vehicle.plant import Plant
    from ..vehicle.road import RoadConfig

    v0, L = UNDERSTEER_SPEED, cfg.vehicle.body.wheelbase
    delta = UNDERSTEER_AY * (L + 0.0005 * v0 * v0) / (v0 * v0)
    ts = cfg.simulation.ts
    n = int(round(UNDERSTEER_TIME / ts))
    torque_max = cfg.vehicle.motor.torque_max
    r_sum = v_sum = 0.0
    n_avg = 0
    try:
        plant = Plant(cfg.vehicle, tire, RoadConfig(mu=1.0), ts=ts, dt=cfg.simulation.dt)
        plant.reset(vx0=v0, seed=0)
        u = PlantInput()
        # a multi-motor car: every motor the same share of its own peak as motor 0
        peaks = [plant.par[OFF_MOTOR + m * N_MOTOR + M_TMAX] / torque_max
                 for m in range(len(plant.motors))] if len(plant.motors) > 1 else None
        integral = 0.0
        for k in range(n):
            t = k * ts
            vx = plant.output("vx")
            err = v0 - vx
            integral += err * ts
            u.motor_torque = min(torque_max, max(0.0, torque_max * (0.5 * err + 0.5 * integral)))
            if peaks is not None:
                u.motor_torques = tuple(s * u.motor_torque for s in peaks)
            u.steering = delta * min(1.0, max(0.0, (t - 0.5) / 0.5))
            plant.step(u)
            if t >= UNDERSTEER_TIME - 1.0:
                r_sum += plant.output("yaw_rate")
                v_sum += plant.output("vx")
                n_avg += 1
    except Exception:  # noqa: BLE001 - a car that cannot corner: the caller falls back
        k_us = math.nan
    else:
        r, vx = r_sum / max(n_avg, 1), v_sum / max(n_avg, 1)
        k_us = (vx * delta / r - L) / (vx * vx) if r > 0 else math.nan
    if len(_cache) > 256:
        _cache.clear()
    _cache[key] = k_us
    return k_us
