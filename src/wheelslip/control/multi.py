"""Slip control of a car with more than one motor: one slip-control stack per motor, each on its
own wheels, with what the car shares computed once (:class:`MultiMotorController`).

Per sample:

1. **speed**: one estimate of the car's speed from all four wheels, the accelerometer and the
   ground-speed sensor when there is one (:func:`shared_speed`: :func:`~.speed.speed_update`
   in its all-wheel-driven mode, holding over a sample that is not finite or not plausible),
   given to every stack (each runs with its own estimator off);
2. **request split**: the driver's request (N m of motor 0, the pedal's scale) is a share
   ``theta`` of the car's drive (or regen) torque at the wheels; the front axle gets
   ``front_share`` of it (default: its motors' share of the capacity, so every motor is asked
   ``theta`` of its own peak), each motor its axle's part through its reduction;
3. **per motor**: the motor's stack steps on its view of the measurement (its wheels in the
   rear slots, the other axle's in the front slots; :mod:`wheelslip.setup.motors`);
4. **stability**: the front motors' stacks run without their own stability layer (the steered
   axle is theirs); the rear stacks' smallest torque scale limits them too; the yaw limit of
   a wheel-motor pair (:func:`yaw_caps`) holds the stronger side's request back while the
   car turns off the steering's yaw-rate reference the way their difference turns it.

The C coordinator (``wheelslip_multi.c``, :mod:`wheelslip.codegen.multi`) does the same step
by step; the compiled loop and the ECU export run it, and the tests hold it equal to this one
bit for bit.

The stacks are the rear-axle stack unchanged, so each keeps its ESC (an optimal slip per
motor), its MPC or PID and its supervisor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..signals import Command, Measurement
from .plausible import plausible
from .speed import front_radius, rear_radius, speed_update
from .stack import StackParams, StackState, reset_state


@dataclass(frozen=True)
class MotorChannel:
    """One motor as the coordinator drives it: its wheels (plant indices) in the stack's rear
    slots and the other axle's in its front slots, whether it drives a front wheel or axle,
    its reduction to the wheel (-), how many wheels it drives, its peak drive and regen
    torques (N m) and whether it only regenerates."""

    name: str
    wheels: tuple[int, int]
    others: tuple[int, int]
    front: bool
    gear: float
    count: int
    drive_max: float
    regen_max: float
    regen_only: bool = False


@dataclass(frozen=True)
class Split:
    """The driver's request shared between the axles: the front axle's share of the wheel
    torque in drive and in regen (None: its motors' share of the car's capacity)."""

    front_drive: float | None = None
    front_regen: float | None = None


@dataclass(frozen=True)
class YawLimit:
    """The yaw moment two wheel motors of one axle may make (:func:`yaw_caps`): when the
    yaw rate is off the steering's reference by more than ``tolerance`` (rad/s) in the
    direction their torque difference turns the car, the stronger side's request is held
    between its own and the weaker side's command, at the weaker one at ``tolerance + band``.
    The reference is the stability layer's, ``v delta / (L + K v^2)`` (``wheelbase`` m,
    ``understeer`` rad s^2/m), above ``v_min`` (m/s)."""

    on: bool = True
    tolerance: float = 0.05
    band: float = 0.3
    wheelbase: float = 2.0
    understeer: float = 0.0
    v_min: float = 1.0


class MultiMotorController:
    """``reset()`` / ``step(measurement) -> Command`` over one stack per motor (module
    docstring). ``stacks``: the motors' controllers (e.g. :class:`~.stack.SlipControlStack`,
    in the plant's motor order); ``channels``: their :class:`MotorChannel`; ``speed``: the
    shared speed estimator's stack parameters (its estimator in the all-wheel-driven mode,
    its plausibility limits; :func:`shared_speed`)."""

    def __init__(self, name: str, stacks: list, channels: tuple[MotorChannel, ...],
                 speed: StackParams, split: Split = Split(), yaw: YawLimit = YawLimit()
                 ) -> None:
        self.name = name
        self.yaw = yaw
        #: the left-right pairs of wheel motors (their indices) whose yaw moment is limited
        self._pairs = wheel_pairs(channels)
        self.stacks = stacks
        self.channels = channels
        #: the shared speed estimator: a stack's parameters and state (its speed estimator in
        #: the all-wheel-driven mode and its plausibility limits; nothing else of it runs)
        self.speed_params = speed
        self.split = split
        self.shared = StackState()
        reset_state(self.shared, speed)
        self._views = [Measurement() for _ in stacks]
        self._shares = (motor_shares(channels, split.front_drive, drive=True),
                        motor_shares(channels, split.front_regen, drive=False))
        self._cmds = [0.0] * len(stacks)
        self._requests = [0.0] * len(stacks)  # each motor's share of the request this sample
        self._active = [False] * len(stacks)
        self._u_prev = 0.0
        #: the rear motors first: their stability scale limits the front ones
        self._order = sorted(range(len(channels)), key=lambda j: channels[j].front)

    def reset(self) -> None:
        for s in self.stacks:
            s.reset()
        reset_state(self.shared, self.speed_params)
        self._cmds = [0.0] * len(self.stacks)
        self._active = [False] * len(self.stacks)
        self._u_prev = 0.0

    def step(self, meas: Measurement) -> Command:
        vx = shared_speed(self.shared, meas.wheel_speed,  # type: ignore[arg-type]  # an array
                          meas.ax, meas.ay, meas.yaw_rate, meas.steering, self._u_prev,
                          meas.brake_pedal, meas.vx_est, meas.ground_speed,
                          _stability(self.stacks[0])[1], self.speed_params)
        req = meas.torque_request
        shares = self._shares[0] if req >= 0.0 else self._shares[1]
        ch0 = self.channels[0]
        theta = req / ch0.drive_max if req >= 0.0 else (
            req / ch0.regen_max if ch0.regen_max > 0.0 else 0.0)
        requests = self._requests
        for j, share in enumerate(shares):
            requests[j] = theta * share
        caps = yaw_caps(self._cmds, requests, self._pairs, meas.yaw_rate, vx, meas.steering,
                        self.yaw)
        scale = 1.0
        cmds = self._cmds
        first = None
        active = False
        for j in self._order:
            ch, stack, view = self.channels[j], self.stacks[j], self._views[j]
            request = requests[j]
            cap = caps[j]
            if cap is not None:  # the yaw limit lowers the strong side's request
                request = min(request, cap) if request >= 0.0 else max(request, cap)
            _view_of(meas, ch, view, vx, request)
            cmd = stack.step(view)
            t = cmd.motor_torque
            if ch.front:  # the rear stacks' stability layer holds the front motors too
                t = min(max(t, -scale * ch.regen_max), scale * ch.drive_max)
            else:
                scale = min(scale, _stability(stack)[0])
            cmds[j] = t
            self._active[j] = cmd.active
            active = active or cmd.active
            if j == 0:
                first = cmd
        self._u_prev = _drive_sign(cmds)
        assert first is not None
        return Command(motor_torque=cmds[0], active=active, kappa_ref=first.kappa_ref,
                       motor_torques=tuple(cmds))

    @property
    def diagnostics(self) -> dict[str, Any]:
        sp = self.shared.speed
        out: dict[str, Any] = {"vx_est": sp.vx, "vx_var": sp.var}
        for j, (ch, s) in enumerate(zip(self.channels, self.stacks, strict=True)):
            for k, v in s.diagnostics.items():
                if k not in ("vx_est", "vx_var"):
                    out[f"{ch.name}_{k}"] = v
            out[f"{ch.name}_active"] = self._active[j]
            out[f"{ch.name}_torque_cmd"] = self._cmds[j]
        return out


def shared_speed(state: StackState, w: list[float], ax: float, ay: float, yaw: float,
                 steer: float, u_prev: float, brake: float, vx_front: float, vg: float,
                 beta: float, p: StackParams) -> float:
    """The speed of a car with more than one motor, estimated once for all its stacks (the C
    ``wheelslip_ctrl_speed``): :func:`~.speed.speed_update` of ``state.speed`` with the rolling
    radii at the last estimate (the front-wheel speed ``vx_front`` before the first),
    ``u_prev`` the motors' commands as one torque (N m), and the speed's rate ``a_x + r v_y``:
    the accelerometer reads ``dv_x/dt - v_y r``, and no wheel corrects an estimate that drifts
    above the car while every wheel drives; ``v_y = beta v_x`` with ``beta`` the rear stack's
    sideslip estimate of the last sample (rad; its stability layer's, leaking toward the rear
    axle's steady state, :func:`~.stability.steady_sideslip`). A sample with an input that is
    not finite, or that no car produces (:func:`~.plausible.plausible`, ``state.plaus``),
    leaves the estimate as it is, as each stack holds on such a sample: one NaN, or one a_x of
    1e200, would stay in it for good."""
    sp = state.speed
    if not math.isfinite(w[0] + w[1] + w[2] + w[3] + ax + ay + yaw + steer + u_prev + brake
                         + vx_front + beta):
        return sp.vx if sp.primed else vx_front
    if not plausible(state.plaus, w, vx_front, ax, ay, brake, yaw, steer, p.plaus):
        return sp.vx if sp.primed else vx_front
    vx_now = sp.vx if sp.primed else vx_front
    rate = ax + yaw * beta * vx_now
    return speed_update(sp, w, rate, u_prev, brake, vx_front,  # type: ignore[arg-type]
                        front_radius(ax, vx_now, p.speed), rear_radius(ax, vx_now, p.speed), vg,
                        p.speed)


def _view_of(meas: Measurement, ch: MotorChannel, view: Measurement, vx: float,
             request: float) -> None:
    """``view`` = ``meas`` as motor ``ch``'s stack reads it: its wheels in the rear slots, the
    car's speed estimate, its share of the request."""
    w = meas.wheel_speed
    vw = view.wheel_speed
    vw[0] = w[ch.others[0]]
    vw[1] = w[ch.others[1]]
    vw[2] = w[ch.wheels[0]]
    vw[3] = w[ch.wheels[1]]
    view.t = meas.t
    view.ax = meas.ax
    view.ay = meas.ay
    view.yaw_rate = meas.yaw_rate
    view.vx_est = vx
    view.torque_request = request
    view.brake_pedal = meas.brake_pedal
    view.steering = meas.steering
    view.ground_speed = meas.ground_speed


def motor_shares(channels: tuple[MotorChannel, ...], front: float | None, drive: bool
            ) -> tuple[float, ...]:
    """Per motor, its torque per unit ``theta`` (N m): ``front`` (None: by capacity) of the
    car's wheel torque to the front axle, the rest to the rear, each axle's part shared by its
    motors and turned into motor torque through their reductions."""
    peak = [(0.0 if (drive and c.regen_only) else (c.drive_max if drive else c.regen_max))
            for c in channels]
    if front is None:
        return tuple(peak)
    wheel = [c.gear * t for c, t in zip(channels, peak, strict=True)]
    total = sum(wheel)
    out = []
    for c, wt in zip(channels, wheel, strict=True):
        axle = sum(w for d, w in zip(channels, wheel, strict=True) if d.front == c.front)
        part = front if c.front else 1.0 - front
        out.append(0.0 if axle <= 0.0 else total * part * (wt / axle) / c.gear)
    return tuple(out)


def _stability(stack) -> tuple[float, float]:
    """A stack's stability layer after its last sample: its torque scale (-) and sideslip
    estimate (rad); (1, 0) for a pass-through. Read from its state rather than its diagnostics
    (which build a dict every call)."""
    state = getattr(stack, "state", None)
    if state is None:
        return 1.0, 0.0
    return float(state.stab.scale), float(state.stab.beta)


def wheel_pairs(channels: tuple[MotorChannel, ...]) -> tuple[tuple[int, int], ...]:
    """(left, right) indices of the wheel motors that share an axle."""
    at = {c.wheels[0]: j for j, c in enumerate(channels) if c.count == 1}
    return tuple((at[left], at[left + 1]) for left in (0, 2) if left in at and left + 1 in at)


def yaw_caps(cmds: list[float], requests: list[float], pairs: tuple[tuple[int, int], ...],
             yaw_rate: float, vx: float, steering: float, lim: YawLimit
             ) -> list[float | None]:
    """Per motor, the torque its request is held to this sample (None: not limited), from
    the last sample's commands ``cmds`` and this sample's ``requests`` (N m;
    :class:`YawLimit`): a bumpless cap, since each stack sees a lower request instead of a
    command it did not make. The cap is a share ``keep`` of the way from the weaker side's
    command to the stronger side's request, ``keep`` falling with the yaw-rate error: a static
    law. (A share of the last commands' difference, the law before, shrank it sample by sample:
    an integrator of high gain whose cycle with the yaw response rippled the stronger side's
    torque at ~9 Hz.)"""
    caps: list[float | None] = [None] * len(cmds)
    if not lim.on or not pairs or vx < lim.v_min:
        return caps
    err = yaw_rate - vx * steering / (lim.wheelbase + lim.understeer * vx * vx)
    excess = abs(err) - lim.tolerance
    if excess <= 0.0:
        return caps
    keep = max(0.0, 1.0 - excess / lim.band)
    for left, right in pairs:
        d = cmds[right] - cmds[left]  # > 0 turns the car left (positive yaw)
        if d * err > 0.0:  # the difference turns the car further off its reference
            strong, weak = (right, left) if abs(cmds[right]) >= abs(cmds[left]) else (left, right)
            caps[strong] = cmds[weak] + (requests[strong] - cmds[weak]) * keep
    return caps


def _drive_sign(cmds: list[float]) -> float:
    """The commands as one torque for the speed estimator: the largest drive torque when any
    motor drives, else the largest regen torque (N m)."""
    hi = max(cmds)
    return hi if hi > 0.0 else min(cmds)
