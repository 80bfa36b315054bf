"""Sensor faults injected into a run: wheel-speed sensor dropouts.

``vehicle.sensors`` has no dropout model (yet), so a sweep injects dropouts between the sensors
and the controller: the scenario's driver is wrapped by :class:`DropoutDriver`, which the runner
steps with each measurement *before* the controller sees it (see
:func:`wheelslip.sim.runner.simulate`). The wrapper first lets the real driver act on the
fault-free measurement, then edits the measurement in place: each selected wheel's sample is lost
with probability ``wheel_dropout_prob`` per controller period, for ``wheel_dropout_samples``
periods; a lost sample is held at the last good value (``mode = "hold"``, what an ECU does on a
CAN time-out) or set to NaN (``mode = "nan"``, to exercise the controller's bad-input handling).
``vx_est`` is recomputed from the (possibly faulty) front wheels. The recorded ``meas_omega_*``
channels therefore show exactly what the controller saw. Test ``test_dropouts_reach_controller``
guards the ordering this relies on; once the sensors model dropouts this belongs there.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np
from pydantic import Field

from ..config import StrictModel
from ..scenarios import Driver, Scenario, TorqueLimits
from ..signals import DriverInput, Measurement

Wheel = Literal["FL", "FR", "RL", "RR"]
WHEELS: tuple[Wheel, ...] = ("FL", "FR", "RL", "RR")
#: Spawn key of the fault generator, so it is independent of the sensor-noise stream.
FAULT_STREAM = 0xFA17


class FaultsConfig(StrictModel):
    """``[faults]``: wheel-speed sensor dropouts (probabilities per controller period)."""

    wheel_dropout_prob: float = Field(
        0.0, ge=0.0, le=1.0, description="probability per period that a wheel's sample is lost"
    )
    wheel_dropout_samples: int = Field(1, ge=1, description="periods each dropout lasts")
    wheel_dropout_mode: Literal["hold", "nan"] = Field("hold", description="hold last or NaN")
    wheel_dropout_wheels: list[Wheel] = Field(
        default_factory=lambda: list(WHEELS), min_length=1, description="wheels that can drop out"
    )

    @property
    def active(self) -> bool:
        return self.wheel_dropout_prob > 0.0


class DropoutDriver:
    """A driver that passes its inner driver's inputs through and injects wheel-speed dropouts
    into the measurement the controller is about to see (module docstring)."""

    def __init__(self, inner: Driver, faults: FaultsConfig, seed: int, radius: float) -> None:
        self.inner = inner
        self.faults = faults
        self.seed = seed
        self.radius = radius
        self._mask = np.array([w in faults.wheel_dropout_wheels for w in WHEELS])
        self._rng = np.random.default_rng([seed, FAULT_STREAM])
        self._left = np.zeros(4, dtype=np.int64)
        self._held: np.ndarray | None = None
        self.n_lost = 0  #: wheel samples lost so far

    def reset(self, limits: TorqueLimits) -> None:
        self.inner.reset(limits)
        self._rng = np.random.default_rng([self.seed, FAULT_STREAM])
        self._left[:] = 0
        self._held = None
        self.n_lost = 0

    def compiled_dropouts(self, periods: int) -> tuple[Driver, np.ndarray, bool, float]:
        """What the compiled loop (:func:`wheelslip.sim.compiled.driver_setup`) needs to run
        this driver after :meth:`reset`: the inner driver, the ``(periods, 4)`` table of the
        samples :meth:`apply` would lose in each period (the same draws: the stream does not
        depend on the measurements), NaN mode and the radius of ``vx_est``."""
        f = self.faults
        draws = np.random.default_rng([self.seed, FAULT_STREAM]).random((periods, 4))
        lost = np.zeros((periods, 4), dtype=np.uint8)
        for j in np.flatnonzero(self._mask):
            free = 0  # first period with no dropout of this wheel running
            for k in np.flatnonzero(draws[:, j] < f.wheel_dropout_prob).tolist():
                if k >= free:
                    free = k + f.wheel_dropout_samples
                    lost[k:free, j] = 1
        return self.inner, lost, f.wheel_dropout_mode == "nan", self.radius

    def step(self, meas: Measurement) -> DriverInput:
        d = self.inner.step(meas)
        self.apply(meas)
        return d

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


def with_faults(scenario: Scenario, faults: FaultsConfig, seed: int, radius: float) -> Scenario:
    """``scenario`` with its driver wrapped by :class:`DropoutDriver` (unchanged if no fault)."""
    if not faults.active:
        return scenario
    make = scenario.make_driver
    return dataclasses.replace(
        scenario, make_driver=lambda: DropoutDriver(make(), faults, seed, radius)
    )
