"""The sweep's faults: ``[faults]`` of a sweep file and ``faults.*`` parameters are a
:class:`~wheelslip.faults.FaultsConfig`, which every run passes to
:func:`wheelslip.sim.runner.simulate` (the injection itself is :mod:`wheelslip.faults`).

:class:`DropoutDriver` and :func:`with_faults` are the former way in (the dropouts as a driver
wrapper, stepped with each measurement before the controller sees it); they stay for code that
uses them and give the same numbers as ``simulate(..., faults=...)``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..faults import WHEELS, Dropout, FaultsConfig
from ..faults.config import Wheel
from ..faults.inject import FAULT_STREAM
from ..scenarios import Driver, Scenario, TorqueLimits
from ..signals import DriverInput, Measurement

__all__ = ["FAULT_STREAM", "WHEELS", "DropoutDriver", "FaultsConfig", "Wheel", "with_faults"]


class DropoutDriver:
    """A driver that passes its inner driver's inputs through and injects wheel-speed dropouts
    (:class:`wheelslip.faults.Dropout`) into the measurement the controller is about to see."""

    def __init__(self, inner: Driver, faults: FaultsConfig, seed: int, radius: float) -> None:
        self.inner = inner
        self.faults = faults
        self.seed = seed
        self.radius = radius
        self._dropout = Dropout(faults, seed, radius)

    @property
    def n_lost(self) -> int:
        """Wheel samples lost so far."""
        return self._dropout.n_lost

    def reset(self, limits: TorqueLimits) -> None:
        self.inner.reset(limits)
        self._dropout.reset()

    def compiled_dropouts(self, periods: int) -> tuple[Driver, np.ndarray, bool, float]:
        """What the compiled loop (:func:`wheelslip.sim.compiled.driver_setup`) needs to run
        this driver after :meth:`reset`: the inner driver, the ``(periods, 4)`` table of the
        samples :meth:`apply` would lose (:meth:`wheelslip.faults.Dropout.lost_table`), NaN
        mode and the radius of ``vx_est``."""
        return (self.inner, self._dropout.lost_table(periods),
                self.faults.wheel_dropout_mode == "nan", self.radius)

    def step(self, meas: Measurement) -> DriverInput:
        d = self.inner.step(meas)
        self.apply(meas)
        return d

    def apply(self, meas: Measurement) -> None:
        """Edit ``meas.wheel_speed`` (and ``vx_est``) in place."""
        self._dropout.apply(meas)


def with_faults(scenario: Scenario, faults: FaultsConfig, seed: int, radius: float) -> Scenario:
    """``scenario`` with its driver wrapped by :class:`DropoutDriver` (unchanged if no dropout)."""
    if not faults.dropout:
        return scenario
    make = scenario.make_driver
    return dataclasses.replace(
        scenario, make_driver=lambda: DropoutDriver(make(), faults, seed, radius)
    )
