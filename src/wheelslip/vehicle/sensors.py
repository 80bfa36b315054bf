"""ECU sensors: four wheel speeds, longitudinal and lateral acceleration, yaw rate.

Each channel group has a delay (a whole number of controller periods Ts) and Gaussian noise from
the plant's seeded :class:`numpy.random.Generator`; wheel speeds can be quantised. The vehicle
speed is estimated from the two undriven front wheels, ``vx_est = r_fixed (w_FL + w_FR)/2``, as on
the rear-driven car; slip is estimated from wheel speeds with the same fixed radius (the paper's
assumption), see :func:`estimate_slip`.
"""

from __future__ import annotations

import numpy as np

from ..rules import delay_samples
from ..signals import Measurement
from ..slip import paper_slip
from .params import SensorsConfig

#: Raw sensor vector layout: 4 wheel speeds (rad/s), ax, ay (m/s^2), yaw rate (rad/s).
N_RAW = 7


class Sensors:
    """Delay line + noise + quantisation of the raw sensor vector (one sample per Ts).

    The noise is drawn from the plant's generator in blocks of :attr:`BLOCK` samples (the same
    seed gives the same numbers; a block draw is much cheaper than one draw per period).
    """

    BLOCK = 2048

    def __init__(self, cfg: SensorsConfig, ts: float) -> None:
        self.cfg = cfg
        self.radius = cfg.wheel_radius
        self._dw = delay_samples(cfg.wheel_speed_delay, ts, "sensors.wheel_speed_delay")
        self._di = delay_samples(cfg.imu_delay, ts, "sensors.imu_delay")
        self._n = max(self._dw, self._di) + 1
        self._buf = np.zeros((self._n, N_RAW))
        self._pos = 0
        self._std = np.array(
            [cfg.wheel_speed_noise] * 4 + [cfg.accel_noise] * 2 + [cfg.yaw_rate_noise]
        )
        self._q = cfg.wheel_speed_quantisation
        self._rng = np.random.default_rng(0)
        self._noise = np.zeros((0, N_RAW))
        self._k = 0

    def reset(self, raw: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Fill the delay line with ``raw`` (the initial truth) and return the first sample."""
        self._rng = rng
        self._buf[:] = raw
        self._pos = 0
        self._noise = np.zeros((0, N_RAW))
        self._k = 0
        return self.sample(raw)

    def sample(self, raw: np.ndarray) -> np.ndarray:
        """Push the current truth, return the delayed, noisy, quantised sample (length 7)."""
        n = self._n
        pos = self._pos + 1
        if pos == n:
            pos = 0
        self._pos = pos
        buf = self._buf
        buf[pos] = raw
        if self._k == self._noise.shape[0]:
            self._noise = self._rng.standard_normal((self.BLOCK, N_RAW)) * self._std
            self._k = 0
        y = self._noise[self._k].copy()
        self._k += 1
        y[:4] += buf[pos - self._dw, :4]  # negative indices wrap around the ring
        y[4:] += buf[pos - self._di, 4:]
        if self._q > 0.0:
            y[:4] = np.round(y[:4] / self._q) * self._q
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
            vx_est=self.radius * 0.5 * (v[0] + v[1]),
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
