"""``[faults]``: the faults of a run, validated once.

Two kinds of description live in the one section:

* the random wheel-speed dropouts of the robustness sweeps (``wheel_dropout_*``, probabilities
  per controller period; their field names are a contract of the sweep files);
* ``[[faults.events]]``: a list of scheduled faults, each a ``kind`` on a ``channel`` from
  ``start`` (s) for ``duration`` (s; left out: until the end of the run), with a ``value`` where
  the kind needs one. Sensor faults act on what the ECU reads, actuator faults on what reaches
  the motor, bus and ECU faults on the SIL's CAN bus (``wheelslip sil`` only).

A section with neither (the default) serialises to nothing, so the hash of a fault-free
configuration is the hash it had before faults existed (:func:`wheelslip.config.config_hash`).
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import Field, model_serializer, model_validator

from ..config import StrictModel

Wheel = Literal["FL", "FR", "RL", "RR"]
WHEELS: tuple[Wheel, ...] = ("FL", "FR", "RL", "RR")

#: The ECU's measured channels (the Measurement's fields; wheel speeds by wheel), in the units
#: of the recorded ``meas_*`` channels: rad/s, m/s^2, rad/s, rad, m/s, (-), N m.
SENSOR_CHANNELS = ("omega_FL", "omega_FR", "omega_RL", "omega_RR", "ax", "ay", "yaw_rate",
                   "steering", "vx_est", "brake_pedal", "torque_request")
#: The actuator: the motor torque command between the controller and the inverter (N m).
ACTUATOR_CHANNELS = ("motor_torque",)
#: The SIL's bus (frames both ways) and the ECU process.
BUS_CHANNELS = ("bus", "ecu")

SENSOR_KINDS = ("stuck", "zero", "offset", "gain", "sign", "noise", "delay")
ACTUATOR_KINDS = ("limit", "lost", "offset")
BUS_KINDS = {"bus": ("loss", "alive_frozen", "checksum", "bus_off"), "ecu": ("kill",)}
KINDS = tuple(dict.fromkeys(SENSOR_KINDS + ACTUATOR_KINDS + BUS_KINDS["bus"] + BUS_KINDS["ecu"]))
Kind = Literal["stuck", "zero", "offset", "gain", "sign", "noise", "delay", "limit", "lost",
               "loss", "alive_frozen", "checksum", "bus_off", "kill"]

#: What ``value`` means per kind (kinds not listed take no value).
VALUE_MEANING = {
    "offset": "the offset, in the channel's unit",
    "gain": "the factor",
    "noise": "the noise's standard deviation, in the channel's unit (> 0)",
    "delay": "the added delay (s, > 0, a multiple of the controller period)",
    "limit": "the largest torque magnitude (N m, >= 0)",
    "loss": "the share of frames lost (0 < loss <= 1; default 1)",
}


def kinds_of(channel: str) -> tuple[str, ...]:
    """The fault kinds a channel takes."""
    if channel in SENSOR_CHANNELS:
        return SENSOR_KINDS
    if channel in ACTUATOR_CHANNELS:
        return ACTUATOR_KINDS
    return BUS_KINDS.get(channel, ())


class FaultEvent(StrictModel):
    """One scheduled fault: ``kind`` on ``channel`` from ``start`` for ``duration`` s."""

    kind: Kind = Field(description="what goes wrong (the kinds of the channel: docs/faults.md)")
    channel: str = Field(description="sensor channel, motor_torque, bus or ecu")
    start: float = Field(ge=0.0, allow_inf_nan=False, description="onset (s)")
    duration: float | None = Field(None, gt=0.0, allow_inf_nan=False,
                                   description="how long (s); left out: until the end")
    value: float | None = Field(None, allow_inf_nan=False, description="the kind's value")
    share: float | None = Field(None, allow_inf_nan=False,
                                description="motor_torque limit/offset as a share of the car's "
                                            "peak motor torque (instead of value)")

    @model_validator(mode="after")
    def _consistent(self) -> FaultEvent:
        allowed = (SENSOR_CHANNELS + ACTUATOR_CHANNELS + BUS_CHANNELS)
        if self.channel not in allowed:
            raise ValueError(f"channel: expected one of {', '.join(allowed)}, got "
                             f"{self.channel!r}")
        kinds = kinds_of(self.channel)
        if self.kind not in kinds:
            raise ValueError(f"kind: expected one of {', '.join(kinds)} on channel "
                             f"{self.channel!r}, got {self.kind!r}")
        k, v = self.kind, self.value
        if self.share is not None:
            if self.channel != "motor_torque" or k not in ("limit", "offset"):
                raise ValueError(f"share: expected only with kind limit or offset on "
                                 f"motor_torque, got share with {k!r} on {self.channel!r}")
            if v is not None:
                raise ValueError("value: expected either value or share, got both")
            if k == "limit" and self.share < 0.0:
                raise ValueError(f"share: expected >= 0 for a limit, got {self.share!r}")
            return self
        needs = k in VALUE_MEANING and k != "loss"
        if needs and v is None:
            raise ValueError(f"value: expected {VALUE_MEANING[k]} for kind {k!r}, got none")
        if k not in VALUE_MEANING and v is not None:
            raise ValueError(f"value: expected none for kind {k!r}, got {v!r}")
        if k in ("noise", "delay") and v is not None and not v > 0.0:
            raise ValueError(f"value: expected {VALUE_MEANING[k]}, got {v!r}")
        if k == "limit" and v is not None and v < 0.0:
            raise ValueError(f"value: expected {VALUE_MEANING[k]}, got {v!r}")
        if k == "loss" and v is not None and not 0.0 < v <= 1.0:
            raise ValueError(f"value: expected {VALUE_MEANING[k]}, got {v!r}")
        return self

    @property
    def end(self) -> float:
        """The time the fault ends (s; inf: it lasts to the end of the run)."""
        return math.inf if self.duration is None else self.start + self.duration

    def on(self, t: float) -> bool:
        """Whether the fault acts at time ``t`` (s; the window [start, end), to 1e-9 s)."""
        return self.start - 1e-9 <= t < self.end - 1e-9

    @property
    def label(self) -> str:
        """``stuck omega_RL @ 1 s`` (for reports)."""
        val = "" if self.value is None else f" {self.value:g}"
        if self.share is not None:
            val = f" {self.share:g} x peak"
        dur = "" if self.duration is None else f" for {self.duration:g} s"
        return f"{self.kind}{val} {self.channel} @ {self.start:g} s{dur}"


class FaultsConfig(StrictModel):
    """``[faults]``: wheel-speed dropouts (probabilities per controller period) and scheduled
    fault events (module docstring)."""

    wheel_dropout_prob: float = Field(
        0.0, ge=0.0, le=1.0, description="probability per period that a wheel's sample is lost"
    )
    wheel_dropout_samples: int = Field(1, ge=1, description="periods each dropout lasts")
    wheel_dropout_mode: Literal["hold", "nan"] = Field("hold", description="hold last or NaN")
    wheel_dropout_wheels: list[Wheel] = Field(
        default_factory=lambda: list(WHEELS), min_length=1, description="wheels that can drop out"
    )
    events: list[FaultEvent] = Field(default_factory=list,
                                     description="scheduled faults ([[faults.events]])")

    @model_serializer(mode="wrap")
    def _without_empty_events(self, handler: Any) -> dict[str, Any]:
        # no events: the dump is the one from before events existed (sweep keys and seeds
        # hash it)
        out = handler(self)
        if not self.events and isinstance(out, dict):
            out.pop("events", None)
        return out

    @property
    def dropout(self) -> bool:
        """Random wheel-speed dropouts are on."""
        return self.wheel_dropout_prob > 0.0

    @property
    def active(self) -> bool:
        """Any fault at all (dropouts or events)."""
        return self.dropout or bool(self.events)

    @property
    def in_loop(self) -> tuple[FaultEvent, ...]:
        """The sensor and actuator events (the closed loop applies them)."""
        return tuple(e for e in self.events if e.channel not in BUS_CHANNELS)

    @property
    def on_bus(self) -> tuple[FaultEvent, ...]:
        """The bus and ECU events (``wheelslip sil`` applies them)."""
        return tuple(e for e in self.events if e.channel in BUS_CHANNELS)
