"""Signals exchanged between plant, driver, runner and controllers (SI units).

Wheel arrays are ordered FL, FR, RL, RR. These are small mutable slot classes on purpose: the
runner reuses them every 5 ms step, and they map one to one onto the C structs of the exported
controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(slots=True)
class DriverInput:
    """What the driver asks for at one instant."""

    torque_request: float = 0.0  #: motor torque request (N m); negative: regen braking
    brake_pedal: float = 0.0  #: hydraulic brake demand, 0..1 of the maximum brake torque (-)
    steering: float = 0.0  #: road-wheel steering angle of the front wheels (rad), positive left


@dataclass(slots=True)
class PlantInput:
    """What reaches the plant's actuators in one controller period."""

    motor_torque: float = 0.0  #: torque command to the inverter (N m), before lag/delay/limits
    brake_pedal: float = 0.0  #: hydraulic brake demand 0..1 (-)
    steering: float = 0.0  #: road-wheel steering angle (rad)
    #: a multi-motor car's commands, one per motor in the plant's order (``Plant.motors``, N m);
    #: None for a one-motor car (``motor_torque``)
    motor_torques: tuple[float, ...] | None = None


@dataclass(slots=True)
class Measurement:
    """What the ECU sees at one sample: sensor values (delayed, noisy) and the driver's inputs."""

    t: float = 0.0  #: time (s)
    wheel_speed: np.ndarray = field(default_factory=lambda: np.zeros(4))  #: rad/s, FL FR RL RR
    ax: float = 0.0  #: longitudinal acceleration, vehicle frame (m/s^2)
    ay: float = 0.0  #: lateral acceleration, vehicle frame (m/s^2)
    yaw_rate: float = 0.0  #: (rad/s)
    vx_est: float = 0.0  #: vehicle speed estimated from the undriven front wheels (m/s)
    torque_request: float = 0.0  #: driver's motor torque request (N m)
    brake_pedal: float = 0.0  #: driver's hydraulic brake demand (-)
    steering: float = 0.0  #: steering angle (rad)
    #: ground-speed sensor: vx at the centre of gravity (m/s); NaN: the car has none
    ground_speed: float = math.nan


@dataclass(slots=True)
class Command:
    """A controller's output for one period."""

    motor_torque: float = 0.0  #: motor torque command (N m)
    active: bool = False  #: the slip controller is overriding the driver
    kappa_ref: float = 0.0  #: signed slip reference in use (paper definitions, fraction)
    #: a multi-motor car's commands, one per motor (``Plant.motors``' order, N m); None: one motor
    motor_torques: tuple[float, ...] | None = None
