"""Faults applied in the closed loop: between the sensors and the controller (sensor faults on the
Measurement the controller is about to read, in place, so the recorded ``meas_*`` channels are
what the controller saw) and between the controller and the plant (actuator faults on the motor
torque command; the recorded ``motor_torque_cmd`` stays the controller's, the plant's
``motor_torque`` shows what the motor made of it).

The Python loop of :func:`wheelslip.sim.runner.simulate` calls :meth:`Injector.sensors` after the
driver has acted on the fault-free measurement and its inputs are written in, and
:meth:`Injector.torque` on the command; a run without faults makes no injector at all.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ..errors import ConfigError
from ..rules import delay_samples
from ..signals import Measurement
from .config import WHEELS, FaultEvent, FaultsConfig

#: Spawn key of the dropout generator, so it is independent of the sensor-noise stream (the
#: sweep's dropouts have drawn from it since they exist).
FAULT_STREAM = 0xFA17
#: Sub-stream of the noise-burst faults (beside the dropouts').
NOISE_STREAM = 1

_WHEEL_INDEX = {f"omega_{w}": i for i, w in enumerate(WHEELS)}
_SCALARS = ("ax", "ay", "yaw_rate", "steering", "vx_est", "brake_pedal", "torque_request")


class Dropout:
    """Random wheel-speed dropouts: each selected wheel's sample is lost with probability
    ``wheel_dropout_prob`` per period for ``wheel_dropout_samples`` periods; a lost sample holds
    the last good value (``hold``, what an ECU does on a CAN time-out) or is NaN (``nan``).
    ``vx_est`` is recomputed from the (possibly faulty) front wheels."""

    def __init__(self, faults: FaultsConfig, seed: int, radius: float) -> None:
        self.faults, self.seed, self.radius = faults, seed, radius
        self._mask = np.array([w in faults.wheel_dropout_wheels for w in WHEELS])
        self._left = np.zeros(4, dtype=np.int64)
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng([self.seed, FAULT_STREAM])
        self._left[:] = 0
        self._held: np.ndarray | None = None
        self.n_lost = 0  #: wheel samples lost so far

    def apply(self, meas: Measurement) -> None:
        """Edit ``meas.wheel_speed`` (and ``vx_est``) in place."""
        f = self.faults
        w = meas.wheel_speed
        if self._held is None:
            self._held = w.copy()
        start = (self._rng.random(4) < f.wheel_dropout_prob) & self._mask & (self._left == 0)
        self._left[start] = f.wheel_dropout_samples
        lost = self._left > 0
        if lost.any():
            w[lost] = self._held[lost] if f.wheel_dropout_mode == "hold" else np.nan
            self._left[lost] -= 1
            self.n_lost += int(lost.sum())
            if lost[0] or lost[1]:
                meas.vx_est = float(self.radius * 0.5 * (w[0] + w[1]))
        self._held[~lost] = w[~lost]

    def lost_table(self, periods: int) -> np.ndarray:
        """The ``(periods, 4)`` table (uint8) of the samples :meth:`apply` loses in each period
        after :meth:`reset`, for the compiled loop: the same draws, since the stream does not
        depend on the measurements."""
        f = self.faults
        draws = np.random.default_rng([self.seed, FAULT_STREAM]).random((periods, 4))
        lost = np.zeros((periods, 4), dtype=np.uint8)
        for j in np.flatnonzero(self._mask):
            free = 0  # first period with no dropout of this wheel running
            for k in np.flatnonzero(draws[:, j] < f.wheel_dropout_prob).tolist():
                if k >= free:
                    free = k + f.wheel_dropout_samples
                    lost[k:free, j] = 1
        return lost


def _get(meas: Measurement, channel: str) -> float:
    i = _WHEEL_INDEX.get(channel)
    return float(meas.wheel_speed[i]) if i is not None else float(getattr(meas, channel))


def _set(meas: Measurement, channel: str, value: float) -> None:
    i = _WHEEL_INDEX.get(channel)
    if i is not None:
        meas.wheel_speed[i] = value
    else:
        setattr(meas, channel, value)


class Injector:
    """The sensor and actuator faults of one run (module docstring). ``ts``: the controller
    period (s); ``peak_torque``: the car's peak motor torque (N m), the scale of ``share``."""

    def __init__(self, faults: FaultsConfig, *, seed: int, radius: float, ts: float,
                 peak_torque: float) -> None:
        self.faults = faults
        self.radius = radius
        self.dropout = Dropout(faults, seed, radius) if faults.dropout else None
        events = faults.in_loop
        self.sensor = [e for e in events if e.channel not in ("motor_torque",)]
        self.actuator = [e for e in events if e.channel == "motor_torque"]
        self.peak = peak_torque
        self.seed = seed
        self._delay = {id(e): delay_samples(e.value or 0.0, ts, "faults.events.value")
                       for e in self.sensor if e.kind == "delay"}
        depth = max(self._delay.values(), default=0) + 1
        self._depth = depth
        self.reset()

    def reset(self) -> None:
        if self.dropout is not None:
            self.dropout.reset()
        self._rng = np.random.default_rng([self.seed, FAULT_STREAM, NOISE_STREAM])
        self._stuck: dict[int, float] = {}
        # the fault-free history of each delayed channel (newest last)
        self._hist: dict[str, deque[float]] = {
            e.channel: deque(maxlen=self._depth) for e in self.sensor if e.kind == "delay"}

    def sensors(self, meas: Measurement) -> None:
        """Apply the dropouts and the sensor events acting at ``meas.t`` to ``meas`` in place."""
        if self.dropout is not None:
            self.dropout.apply(meas)
        if not self.sensor:
            return
        for ch, h in self._hist.items():
            h.append(_get(meas, ch))
        t = meas.t
        front = False
        for e in self.sensor:
            if not e.on(t):
                continue
            x = _get(meas, e.channel)
            _set(meas, e.channel, self._faulty(e, x))
            front = front or e.channel in ("omega_FL", "omega_FR")
        if front and not any(e.channel == "vx_est" and e.on(t) for e in self.sensor):
            w = meas.wheel_speed  # the ECU's vx_est is the front axle's speed
            meas.vx_est = float(self.radius * 0.5 * (w[0] + w[1]))

    def _faulty(self, e: FaultEvent, x: float) -> float:
        k = e.kind
        if k == "stuck":
            return self._stuck.setdefault(id(e), x)
        if k == "zero":
            return 0.0
        if k == "offset":
            return x + float(e.value)  # type: ignore[arg-type]
        if k == "gain":
            return x * float(e.value)  # type: ignore[arg-type]
        if k == "sign":
            return -x
        if k == "noise":
            return x + float(e.value) * float(self._rng.standard_normal())  # type: ignore[arg-type]
        # delay: the fault-free value of n periods ago (the oldest kept before the run's start)
        h = self._hist[e.channel]
        n = self._delay[id(e)]
        return h[max(0, len(h) - 1 - n)]

    def torque(self, t: float, command: float) -> float:
        """The motor torque reaching the inverter at ``t`` for the controller's ``command``."""
        u = command
        for e in self.actuator:
            if not e.on(t):
                continue
            if e.kind == "lost":
                u = 0.0
                continue
            v = float(e.value) if e.share is None else e.share * self.peak  # type: ignore[arg-type]
            if e.kind == "limit":
                u = min(max(u, -v), v)
            else:  # offset
                u = u + v
        return u


def injector(faults: FaultsConfig | None, *, seed: int, radius: float, ts: float,
             peak_torque: float) -> Injector | None:
    """The injector of a run's faults, or None when there is nothing to inject in the loop (the
    fault-free run is then the loop as it always was)."""
    if faults is None or not (faults.dropout or faults.in_loop):
        return None
    return Injector(faults, seed=seed, radius=radius, ts=ts, peak_torque=peak_torque)


def first_detection(t: np.ndarray, fault_code: np.ndarray | None, onset: float) -> float | None:
    """Seconds from ``onset`` to the first sample at or after it with a non-zero ``fault_code``
    (the controller's diagnostic), or None (no such channel, or never set)."""
    if fault_code is None:
        return None
    code = np.nan_to_num(np.asarray(fault_code, dtype=float))
    hit = np.flatnonzero((t >= onset - 1e-9) & (code != 0.0))
    return None if hit.size == 0 else float(t[hit[0]] - onset)



def injector_for(faults: FaultsConfig, radius: float, ts: float, peak_torque: float, seed: int,
                 controller=None) -> Injector | None:
    """:func:`injector` for a run of a car with the ECU's wheel ``radius`` (m), period ``ts``
    (s) and peak motor torque (N m). Bus and ECU faults need a controller on the SIL's bus (one
    with a true ``bus_faults`` attribute): elsewhere a ConfigError."""
    if faults.on_bus and not getattr(controller, "bus_faults", False):
        e = faults.on_bus[0]
        raise ConfigError(f"faults.events: channel {e.channel!r} ({e.kind}): expected in "
                          "`wheelslip sil` only (the bus and the ECU process are the SIL's)")
    return injector(faults, seed=seed, radius=radius, ts=ts, peak_torque=peak_torque)


#: The controller's diagnostic a detection time is read from (recorded as ``ctrl_fault_code``),
#: when the controller has one.
FAULT_CODE = "ctrl_fault_code"


def fault_metrics(t: np.ndarray, channels: dict[str, np.ndarray],
                  faults: FaultsConfig) -> dict[str, float | None]:
    """A faulty run's extra metrics: ``fault_onset_s`` (the first event's start) and
    ``fault_detect_s`` (seconds from it to the first non-zero ``ctrl_fault_code``; None without
    that diagnostic or when it stays 0); {} for a run without fault events."""
    if not faults.events:
        return {}
    onset = min(e.start for e in faults.events)
    return {"fault_onset_s": onset,
            "fault_detect_s": first_detection(t, channels.get(FAULT_CODE), onset)}
