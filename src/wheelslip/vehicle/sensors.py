"""ECU sensors: four wheel speeds, longitudinal and lateral acceleration, yaw rate (and a
ground-speed sensor on a car that has one, :class:`GroundSpeedSensor`).

Each channel group has a delay (a whole number of controller periods Ts) and Gaussian noise from
the plant's seeded :class:`numpy.random.Generator`; wheel speeds can be quantised. The vehicle
speed is estimated from the two undriven front wheels, ``vx_est = r_fixed (w_FL + w_FR)/2``, as on
the rear-driven car; slip is estimated from wheel speeds with the same fixed radius (the paper's
assumption), see :func:`estimate_slip`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import jit_cache
from ..aot import ahead
from ..jit import njit
from ..rules import delay_samples
from ..signals import Measurement
from ..slip import paper_slip
from .params import SensorsConfig

#: Raw sensor vector layout: 4 wheel speeds (rad/s), ax, ay (m/s^2), yaw rate (rad/s).
N_RAW = 7


@njit(cache=True, **jit_cache.NO_NRT)
def front_axle_speed(radius, w_fl, w_fr):
    """Vehicle speed (m/s) from the undriven front wheels' speeds (rad/s) and ``radius`` (m)."""
    return radius * 0.5 * (w_fl + w_fr)


@njit(cache=True, **jit_cache.NO_NRT)
def sample_into(buf, pos, dw, di, q, noise_row, raw, y):
    """One sensor sample: push ``raw`` (the truth, length 7) into the ring ``buf`` (position in
    ``pos[0]``), write the delayed truth + ``noise_row`` into ``y``, quantise the wheel speeds by
    ``q`` (rad/s, 0: off). ``dw``, ``di``: wheel-speed and IMU delays in samples. Shared by
    :meth:`Sensors.sample` and the compiled loop (:mod:`wheelslip.sim.compiled`)."""
    n = buf.shape[0]
    p = pos[0] + 1
    if p == n:
        p = 0
    pos[0] = p
    for j in range(N_RAW):
        buf[p, j] = raw[j]
    iw = p - dw
    if iw < 0:
        iw += n
    ii = p - di
    if ii < 0:
        ii += n
    for j in range(4):
        y[j] = noise_row[j] + buf[iw, j]
    for j in range(4, N_RAW):
        y[j] = noise_row[j] + buf[ii, j]
    if q > 0.0:
        for j in range(4):
            y[j] = np.rint(y[j] / q) * q


#: :func:`sample_into` and :func:`front_axle_speed` as called from Python (built ahead of time,
#: :mod:`wheelslip.aot`)
sample_into_entry = ahead("sample_into", sample_into,
                          "void(f8[:, ::1], i8[::1], i8, i8, f8, f8[::1], f8[::1], f8[::1])")
front_axle_speed_entry = ahead("front_axle_speed", front_axle_speed, "f8(f8, f8, f8)")


@dataclass(frozen=True)
class SensorParams:
    """The sensors resolved for a controller period (:func:`sensor_params`): delays in samples,
    the noise's standard deviations, the quantum and the ECU's wheel radius."""

    radius: float  #: the ECU's one wheel radius (m)
    delay_wheel: int  #: wheel-speed delay (samples)
    delay_imu: int  #: a_x, a_y and yaw-rate delay (samples)
    std: tuple[float, ...]  #: noise standard deviation of each raw channel (length 7)
    quantisation: float  #: wheel-speed quantum (rad/s, 0: off)
    ground_speed: bool = False  #: the car has a ground-speed sensor
    delay_ground: int = 0  #: its delay (samples)
    ground_noise: float = 0.0  #: its noise standard deviation (m/s)


def sensor_params(cfg: SensorsConfig, ts: float) -> SensorParams:
    """``[vehicle.sensors]`` at the controller period ``ts`` (s); ConfigError for a delay that is
    not a whole number of periods."""
    return SensorParams(
        radius=cfg.wheel_radius,
        delay_wheel=delay_samples(cfg.wheel_speed_delay, ts, "sensors.wheel_speed_delay"),
        delay_imu=delay_samples(cfg.imu_delay, ts, "sensors.imu_delay"),
        std=(cfg.wheel_speed_noise,) * 4 + (cfg.accel_noise,) * 2 + (cfg.yaw_rate_noise,),
        quantisation=cfg.wheel_speed_quantisation,
        ground_speed=cfg.ground_speed,
        delay_ground=delay_samples(cfg.ground_speed_delay, ts, "sensors.ground_speed_delay"),
        ground_noise=cfg.ground_speed_noise,
    )


#: Second word of the ground-speed sensor's noise seed ``(seed, GROUND_STREAM)``: its own stream,
#: so the plant's sensor noise is the same with and without it.
GROUND_STREAM = 0x67726F756E64


class GroundSpeedSensor:
    """The ground-speed sensor (``[vehicle.sensors] ground_speed``): the true vx at the centre of
    gravity (m/s), delayed by whole periods, plus Gaussian noise from its own seeded stream. The
    plant's :class:`Sensors` do not see vx; the loop (:mod:`wheelslip.sim.backends`) samples it
    from the plant's outputs into :attr:`Measurement.ground_speed` (NaN without the sensor)."""

    def __init__(self, params: SensorParams) -> None:
        self.delay = params.delay_ground
        self.std = params.ground_noise
        self.buf = np.zeros(self.delay + 1)
        self.pos = np.zeros(1, dtype=np.int64)  #: ring position (an array: numba updates it)
        self._rng = np.random.default_rng(0)

    def reset(self, vx: float, seed: int) -> float:
        """Fill the delay line with ``vx`` (m/s), seed the noise, return the first sample."""
        self._rng = np.random.default_rng((seed, GROUND_STREAM))
        self.buf[:] = vx
        self.pos[0] = 0
        return self.sample(vx)

    def take_noise(self, n: int) -> np.ndarray:
        """The noise (m/s) of the next ``n`` samples, the numbers :meth:`sample` would draw (the
        compiled loop's)."""
        return self.std * self._rng.standard_normal(n)

    def sample(self, vx: float) -> float:
        """Push the true ``vx`` (m/s), return the delayed, noisy reading (m/s)."""
        return ground_sample(self.buf, self.pos, self.delay, vx,
                             self.std * self._rng.standard_normal())


@njit(cache=True, **jit_cache.NO_NRT)
def ground_sample(buf, pos, delay, vx, noise):
    """Push ``vx`` (m/s) into the ring ``buf`` (position ``pos[0]``) and return the reading
    ``delay`` samples old plus ``noise`` (m/s); shared by :class:`GroundSpeedSensor` and the
    compiled loop."""
    n = buf.shape[0]
    p = pos[0] + 1
    if p == n:
        p = 0
    pos[0] = p
    buf[p] = vx
    i = p - delay
    if i < 0:
        i += n
    return buf[i] + noise


class Sensors:
    """Delay line + noise + quantisation of the raw sensor vector (one sample per Ts).

    The noise is drawn from the plant's generator in blocks of :attr:`BLOCK` samples (the same
    seed gives the same numbers; a block draw is much cheaper than one draw per period);
    :meth:`take_noise` hands the next rows of that same stream to the compiled loop.
    """

    BLOCK = 2048

    def __init__(self, params: SensorParams) -> None:
        self.params = params
        self.radius = params.radius
        self.delay_wheel = params.delay_wheel
        self.delay_imu = params.delay_imu
        self.buf = np.zeros((max(self.delay_wheel, self.delay_imu) + 1, N_RAW))
        self.pos = np.zeros(1, dtype=np.int64)  #: ring position (an array: numba updates it)
        self._std = np.array(params.std)
        self.quantisation = params.quantisation
        self._rng = np.random.default_rng(0)
        self._noise = np.zeros((0, N_RAW))
        self._k = 0

    def reset(self, raw: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Fill the delay line with ``raw`` (the initial truth) and return the first sample."""
        self._rng = rng
        self.buf[:] = raw
        self.pos[0] = 0
        self._noise = np.zeros((0, N_RAW))
        self._k = 0
        return self.sample(raw)

    def _next_block(self) -> None:
        self._noise = self._rng.standard_normal((self.BLOCK, N_RAW)) * self._std
        self._k = 0

    def take_noise(self, n: int) -> np.ndarray:
        """The noise rows of the next ``n`` samples, shape (n, 7), from the same block stream
        :meth:`sample` reads (it continues after them)."""
        rows = []
        need = n
        while need > 0:
            if self._k == self._noise.shape[0]:
                self._next_block()
            m = min(need, self._noise.shape[0] - self._k)
            rows.append(self._noise[self._k : self._k + m])
            self._k += m
            need -= m
        return np.concatenate(rows) if rows else np.zeros((0, N_RAW))

    def sample(self, raw: np.ndarray) -> np.ndarray:
        """Push the current truth, return the delayed, noisy, quantised sample (length 7)."""
        if self._k == self._noise.shape[0]:
            self._next_block()
        y = np.empty(N_RAW)
        sample_into_entry(self.buf, self.pos, self.delay_wheel, self.delay_imu, self.quantisation,
                    self._noise[self._k], raw, y)
        self._k += 1
        return y

    def measurement(self, t: float, y: np.ndarray) -> Measurement:
        """Wrap a sample into a :class:`~wheelslip.signals.Measurement` (driver fields left 0)."""
        v = y.tolist()
        return Measurement(
            t=t,
            wheel_speed=y[:4],
            ax=v[4],
            ay=v[5],
            yaw_rate=v[6],
            vx_est=front_axle_speed_entry(self.radius, v[0], v[1]),
        )


def estimate_vx(meas: Measurement, radius: float) -> float:
    """Vehicle speed (m/s) from the two undriven front wheels with a fixed ``radius`` (m)."""
    return float(radius * 0.5 * (meas.wheel_speed[0] + meas.wheel_speed[1]))


def estimate_slip(meas: Measurement, radius: float) -> np.ndarray:
    """Estimated slips of the rear wheels (RL, RR) in the paper's definitions (-).

    Uses the measured wheel speeds, the fixed ``radius`` (m) and ``meas.vx_est``; driving slip
    ``(w r - vx)/(w r)`` where the wheel is faster than the estimated speed, braking slip
    ``(w r - vx)/vx`` otherwise (:func:`wheelslip.slip.paper_slip`).
    """
    return paper_slip(meas.wheel_speed[2:4], meas.vx_est, radius)
