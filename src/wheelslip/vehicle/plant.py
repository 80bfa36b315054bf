"""The simulated car as seen by the ECU: ``Plant.reset(...)`` / ``Plant.step(u)`` (SI units).

A car with more than one motor (``[vehicle.drivetrain] layout``) takes one command per motor,
``PlantInput.motor_torques``, in the order of ``plant.motors``.

One :meth:`Plant.step` advances one controller period ``ts`` with ``ts/dt`` fixed RK4 steps in a
single numba call (:func:`wheelslip.vehicle.integrate.integrate_with`), then samples the sensors.
``plant.outputs`` (names in ``plant.channels``) holds the ground truth after the last step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import validate
from ..errors import ConfigError, SimulationDiverged
from ..signals import Measurement, PlantInput
from ..tire import MagicFormula52
from ..tire.kernel import effective_rolling_radius_entry
from . import dynamics as D
from . import integrate as IN
from . import layout as LY
from . import packing as PK
from .params import GRAVITY, VehicleConfig
from .road import RoadConfig
from .sensors import N_RAW, SensorParams, Sensors, sensor_params

#: Default plant integration step (s); see docs/vehicle.md for the step-halving study.
DEFAULT_DT = 0.0025
#: Indices into the outputs of the raw sensor vector (4 wheel speeds, ax, ay, yaw rate).
RAW_INDEX = np.array([LY.O_OM, LY.O_OM + 1, LY.O_OM + 2, LY.O_OM + 3, LY.O_AX, LY.O_AY,
                      LY.O_VX + 2])


def _ratio(ts: float, dt: float) -> int:
    if not (ts > 0.0 and dt > 0.0 and math.isfinite(ts) and math.isfinite(dt)):
        raise ConfigError(f"plant: expected ts > 0 and dt > 0, got ts={ts!r}, dt={dt!r}")
    q = ts / dt
    n = int(round(q))
    if n < 1 or abs(q - n) > 1e-9:
        raise ConfigError(f"plant: ts/dt must be an integer, got ts={ts} s / dt={dt} s = {q:.9g}")
    return n


@dataclass(frozen=True)
class PlantParams:
    """A plant resolved (:func:`plant_params`): everything :class:`Plant` takes, checked once.

    ``par`` is the packed parameter vector (vehicle | tire | state bounds | road,
    :mod:`.packing`), read-only: each plant copies it."""

    par: np.ndarray
    tire: MagicFormula52  #: the tire on all four wheels
    road: RoadConfig
    ts: float  #: controller period (s)
    dt: float  #: integration step (s)
    n_sub: int  #: integration steps per period
    sensors: SensorParams
    #: static load of the front and of the rear axle on the road's grade (N)
    axle_weight: tuple[float, float]
    downforce_factor: float  #: downforce per (m/s)^2 (N s^2/m^2)
    downforce_front: float  #: the front axle's share of the downforce (-)
    gear_ratio: float  #: motor 0 to its wheel(s) (-)
    layout: str  #: the drivetrain layout (:data:`~.layout.LAYOUTS`)
    #: its motors' names, in the plant's order (:data:`~.layout.MOTOR_NAMES`)
    motors: tuple[str, ...]


def plant_params(
    vehicle: VehicleConfig,
    tire: MagicFormula52,
    road: RoadConfig | dict | None = None,
    *,
    ts: float = 0.005,
    dt: float = DEFAULT_DT,
) -> PlantParams:
    """The plant of ``vehicle`` with ``tire`` on ``road`` (a RoadConfig or a dict of its fields;
    default: a uniform road) at controller period ``ts`` and integration step ``dt`` (s);
    ConfigError for a period, a delay or a time constant the integration cannot take."""
    if road is None:
        road = RoadConfig()
    elif isinstance(road, dict):
        road = validate(RoadConfig, road, "road")
    ts, dt = float(ts), float(dt)
    n_sub = _ratio(ts, dt)
    if vehicle.brakes.hold_time_constant < 2.0 * dt:
        raise ConfigError(
            f"brakes.hold_time_constant: expected >= 2 dt = {2 * dt} s, "
            f"got {vehicle.brakes.hold_time_constant} s"
        )
    for where, mo in _motors(vehicle):  # (packed per motor, in steps: par[M_ND])
        _check_delay(f"{where}.delay", mo.delay, dt)
    par = PK.pack_parameters(vehicle, tire.packed, road, dt)
    par.flags.writeable = False
    bd, ae = vehicle.body, vehicle.aero
    wgt = bd.mass * GRAVITY * math.cos(road.grade)
    return PlantParams(
        par=par, tire=tire, road=road, ts=ts, dt=dt, n_sub=n_sub,
        sensors=sensor_params(vehicle.sensors, ts),
        axle_weight=(wgt * bd.cg_to_rear / bd.wheelbase, wgt * bd.cg_to_front / bd.wheelbase),
        downforce_factor=0.5 * ae.air_density * ae.downforce_area,
        downforce_front=ae.balance_front,
        gear_ratio=vehicle.driveline.gear_ratio,
        layout=vehicle.drivetrain.layout, motors=LY.MOTOR_NAMES[vehicle.drivetrain.layout],
    )


def _motors(vehicle: VehicleConfig):
    """(config path, MotorConfig) of the car's motor configurations: the rear, the front."""
    out = [("motor", vehicle.motor)]
    if vehicle.drivetrain.front is not None:
        out.append(("drivetrain.front.motor", vehicle.drivetrain.front.motor))
    return out


def _check_delay(field: str, delay: float, dt: float) -> None:
    """ConfigError naming ``field`` unless the transport ``delay`` (s) is a multiple of dt."""
    if abs(delay / dt - PK.motor_delay_steps(delay, dt)) > 1e-9:
        raise ConfigError(f"{field}: expected a multiple of dt = {dt} s, got {delay} s")


class Plant:
    """Vehicle + tires + driveline + LSD + brakes + sensors.

    Parameters
    ----------
    vehicle : VehicleConfig
    tire : MagicFormula52
        The tire on all four wheels; the road's mu multiplies its LMUX and LMUY per wheel.
    road : RoadConfig (or a dict of its fields)
    ts : float
        Controller period (s).
    dt : float
        Integration step (s); ``ts/dt`` must be an integer.

    :meth:`of` makes the plant of a :class:`PlantParams` resolved before
    (:func:`wheelslip.setup.resolve`).
    """

    def __init__(
        self,
        vehicle: VehicleConfig,
        tire: MagicFormula52,
        road: RoadConfig | dict | None = None,
        *,
        ts: float = 0.005,
        dt: float = DEFAULT_DT,
    ) -> None:
        self._start(plant_params(vehicle, tire, road, ts=ts, dt=dt))

    @classmethod
    def of(cls, params: PlantParams) -> Plant:
        """The plant of the resolved ``params``."""
        plant = cls.__new__(cls)
        plant._start(params)
        return plant

    def _start(self, params: PlantParams) -> None:
        self.params = params
        self.tire = params.tire
        self.road = params.road
        self.ts = params.ts
        self.dt = params.dt
        self.n_sub = params.n_sub
        self.motors = params.motors
        self.layout = params.layout
        self.par = params.par.copy()
        nmot = len(self.motors)
        nx = int(self.par[LY.P_NX])
        self.sensors = Sensors(params.sensors)
        self.channels: tuple[str, ...] = LY.CHANNELS + LY.extra_channels(self.layout)
        self.state_names: tuple[str, ...] = (LY.STATE_NAMES
                                             + LY.EXTRA_STATE_NAMES[self.layout])
        self.state = np.zeros(nx)
        self.outputs = np.zeros(len(self.channels))
        self.t = 0.0
        self._k = 0
        #: each motor's command transport delay (ring buffers, N m; one row per motor)
        self.delay_buf = np.zeros((nmot, max(int(self.par[LY.OFF_MOTOR + m * LY.N_MOTOR
                                                           + LY.M_ND]) for m in range(nmot))))
        self.delay_pos = np.zeros(nmot, dtype=np.int64)  #: their positions
        self._u = np.zeros(LY.NU)
        self._scratch = (D.tire_rows_entry(self.par), IN.new_work(), np.empty(LY.NU))
        self._integrate = IN.integrator(self.par)  #: the RK4 of this tire's version (compiled)
        self.rng = np.random.default_rng(0)
        self.sample = np.zeros(N_RAW)  #: the last sensor sample (4 wheel speeds, ax, ay, yaw rate)

    # ------------------------------------------------------------------ initial state
    def initial_state(self, vx0: float, *, yaw: float = 0.0, x: float = 0.0, y: float = 0.0
                      ) -> np.ndarray:
        """State with the car at ``vx0`` (m/s), wheels free-rolling, static loads + downforce,
        driveline untwisted with each axle motor turning with its wheels."""
        pp = self.params
        s = np.zeros(len(self.state_names))
        s[LY.X_X], s[LY.X_Y], s[LY.X_PSI], s[LY.X_VX] = x, y, yaw, vx0
        down = pp.downforce_factor * vx0 * vx0
        w_f, w_r = pp.axle_weight
        fz_f = 0.5 * (w_f + pp.downforce_front * down)
        fz_r = 0.5 * (w_r + (1 - pp.downforce_front) * down)
        # the tire block of par (= tire.packed, but writable: the signature the plant compiles)
        p = self.par[LY.OFF_TIRE : LY.OFF_TIRE + self.tire.packed.shape[0]]
        for i, fz in enumerate((fz_f, fz_f, fz_r, fz_r)):
            om = vx0 / self.tire.r0
            for _ in range(4):  # Re depends (weakly) on omega
                om = vx0 / effective_rolling_radius_entry(p, fz, om)
            s[LY.X_OM + i] = om
        for m in range(len(self.motors)):  # axle motors turn with their wheels
            o = LY.OFF_MOTOR + m * LY.N_MOTOR
            if self.par[o + LY.M_KIND] == LY.KIND_AXLE:
                il = LY.X_OM + int(self.par[o + LY.M_WHEEL])
                s[int(self.par[o + LY.M_XWM])] = self.par[o + LY.M_G] * 0.5 * (s[il] + s[il + 1])
        return s

    def reset(
        self,
        vx0: float = 0.0,
        *,
        seed: int = 0,
        yaw: float = 0.0,
        x: float = 0.0,
        y: float = 0.0,
        state: np.ndarray | None = None,
    ) -> Measurement:
        """Start at ``vx0`` (m/s) (or at a full ``state``), seed the sensor noise, return the
        first measurement (t = 0)."""
        if not (math.isfinite(vx0) and abs(vx0) < 150.0):
            raise ConfigError(f"reset: expected |vx0| < 150 m/s, got {vx0!r}")
        if state is not None:
            st = np.array(state, dtype=np.float64)
            if st.shape != self.state.shape:
                raise ConfigError(f"reset: state must have shape {self.state.shape}, "
                                  f"got {st.shape}")
            self.state = st
        else:
            self.state = self.initial_state(vx0, yaw=yaw, x=x, y=y)
        self.t = 0.0
        self._k = 0
        self.delay_buf[:] = 0.0
        self.delay_pos[:] = 0
        self._u[:] = 0.0
        self.rng = np.random.default_rng(seed)
        self._integrate(self.state, 0.0, self._u, self.par, self.delay_buf, self.delay_pos, 0,
                        self.dt, self.outputs, *self._scratch)  # no step: the outputs at t = 0
        # the step's arrays, checked once: step() calls the extension unchecked while they are
        # these very objects (2 us a period, a fifth of a step)
        self._trusted = (self._integrate.trusted(
            self.state, 0.0, self._u, self.par, self.delay_buf, self.delay_pos, self.n_sub,
            self.dt, self.outputs, *self._scratch),
            self.state, self.par, self.outputs, self.delay_buf, self.delay_pos)
        raw = self.outputs[RAW_INDEX]
        self.sample = self.sensors.reset(raw, self.rng)
        return self.sensors.measurement(0.0, self.sample)

    # ------------------------------------------------------------------ one period
    def step(self, u: PlantInput) -> Measurement:
        """Hold ``u`` for one period ts, integrate, sample the sensors; returns the measurement."""
        uu = self._u
        uu[0] = u.motor_torque
        uu[1] = u.brake_pedal
        uu[2] = u.steering
        if u.motor_torques is not None:
            if len(u.motor_torques) != len(self.motors):
                raise ConfigError(f"motor_torques: expected {len(self.motors)} commands "
                                  f"({', '.join(self.motors)}), got {len(u.motor_torques)}")
            for m, cmd in enumerate(u.motor_torques):
                uu[LY.motor_input(m)] = cmd
        elif len(self.motors) > 1:
            raise ConfigError(f"motor_torques: the {self.layout} layout takes one command per "
                              f"motor ({', '.join(self.motors)}), got motor_torque alone")
        fn, state, par, outputs, dbuf, dpos = self._trusted
        if not (self.state is state and self.par is par and self.outputs is outputs
                and self.delay_buf is dbuf and self.delay_pos is dpos and type(self.t) is float):
            fn = self._integrate  # replaced since the reset: checked
        bad = fn(
            self.state, self.t, uu, self.par, self.delay_buf, self.delay_pos, self.n_sub, self.dt,
            self.outputs, *self._scratch,
        )
        self._k += 1
        self.t = self._k * self.ts
        if bad >= 0:
            raise self.diverged(bad)
        self.sample = self.sensors.sample(self.outputs[RAW_INDEX])
        meas = self.sensors.measurement(self.t, self.sample)
        meas.torque_request = u.motor_torque
        meas.brake_pedal = u.brake_pedal
        meas.steering = u.steering
        return meas

    def diverged(self, bad: int) -> SimulationDiverged:
        """The error for state ``bad`` found out of bounds at the current time."""
        return SimulationDiverged(
            f"t = {self.t:.3f} s: state {self.state_names[bad]} = {float(self.state[bad])!r} "
            f"(expected finite and |value| <= {self.par[LY.OFF_BOUNDS + bad]:g})"
        )

    def set_period(self, k: int) -> None:
        """Set the clock to period ``k`` (t = k ts), after ``k`` periods were integrated
        elsewhere (the compiled loop advances ``state`` and the buffers in place)."""
        self._k = k
        self.t = k * self.ts

    def output(self, name: str) -> float:
        """One ground-truth output by channel name (slow; for tests and scripts)."""
        return float(self.outputs[self.channels.index(name)])
