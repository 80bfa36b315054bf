"""Fault injection: ``[faults]`` (:mod:`.config`) and the faults applied in the closed loop
(:mod:`.inject`: sensor faults between the sensors and the controller, actuator faults between
the controller and the plant). The SIL's bus and ECU faults are applied by :mod:`wheelslip.sil`.
docs/faults.md lists every kind."""

from .config import (
    ACTUATOR_CHANNELS,
    BUS_CHANNELS,
    KINDS,
    SENSOR_CHANNELS,
    WHEELS,
    FaultEvent,
    FaultsConfig,
    kinds_of,
)
from .inject import (
    FAULT_STREAM,
    Dropout,
    Injector,
    fault_metrics,
    first_detection,
    injector,
    injector_for,
)

__all__ = [
    "ACTUATOR_CHANNELS",
    "BUS_CHANNELS",
    "FAULT_STREAM",
    "KINDS",
    "SENSOR_CHANNELS",
    "WHEELS",
    "Dropout",
    "FaultEvent",
    "FaultsConfig",
    "Injector",
    "fault_metrics",
    "first_detection",
    "injector",
    "injector_for",
    "kinds_of",
]
