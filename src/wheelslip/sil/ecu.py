"""The ECU process of ``wheelslip sil``: the exported C controller (ctypes), or an FMU
controller (FMPy), behind the bus.

``python -m wheelslip.sil.ecu --lib LIB --bus virtual --port P --wheel-radius R`` (or
``--fmu fmu:PATH --ts TS`` in place of ``--lib``; or ``--car LIB --motors RL,RR,FL,FR``, the
export of a car with more than one motor, which sends a command and a status frame per motor).
Frames are
unpacked and packed with the DBC through cantools (the same DBC whose C packers ``export-c --dbc``
writes). On every TICK the controller steps once with the latest value of each signal; a signal
whose latest frame is older than ``--input-timeout`` (s) is NaN, so lost frames take the
controller's bad-input path. The process exits when the simulator is silent for ``--timeout`` s,
closes the bus, or sends STOP: it never outlives the simulator.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

import numpy as np

from ..codegen.dbc import ECU_MESSAGES, VEHICLE, MotorFrames, checksum, load_db
from ..signals import Measurement
from .protocol import STOP, TICK, TOCK, clock, clock_time, open_bus


def _clip(v: float, lo: float, hi: float) -> float:
    """``v`` within a signal's range (not finite: 0)."""
    return min(max(v, lo), hi) if math.isfinite(v) else 0.0


class Sender(MotorFrames):
    """The ECU's command and status frames of one motor (None: the one-motor car's frames):
    each step the torque, the controller's flags and its telemetry, the alive counter moved
    and the checksum set; frozen (a hung task), the last command frame again."""

    def __init__(self, db: Any, motor: str | None) -> None:
        super().__init__(db, motor)
        self.alive = 0
        self.last: bytes | None = None

    def frames(self, torque: float, cmd: Any, d: dict[str, Any], frozen: bool
               ) -> tuple[tuple[int, bytes], tuple[int, bytes]]:
        sig, key = self.sig, self.diag
        if frozen and self.last is not None:
            raw = self.last  # a hung task: the same frame again, counter not moving
        else:
            self.alive = (self.alive + 1) % 16
            active = cmd.active if self.motor is None else d[key("active")]
            buf = bytearray(self.cmd.encode({
                sig["motor_torque_cmd"]: _clip(torque, -3276.8, 3276.7),
                sig["ctrl_active"]: int(active), sig["mode"]: int(d.get(key("mode_id"), 0)),
                "alive_counter": self.alive, "checksum": 0}))
            buf[7] = checksum(bytes(buf), self.cmd.frame_id)
            raw = self.last = bytes(buf)
        kref = cmd.kappa_ref if self.motor is None else d[key("kappa_ref")]
        status = self.slip.encode({
            sig["kappa_ref"]: _clip(kref, -0.32768, 0.32767),
            sig["kappa_hat"]: _clip(d.get(key("kappa_hat"), 0.0), -0.32768, 0.32767),
            sig["esc_enabled"]: int(d.get(key("esc_enabled"), 0)),
            sig["fault_code"]: int(d.get(key("fault_code"), 0)) & 0xFFFF})
        return (self.cmd.frame_id, raw), (self.slip.frame_id, status)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="wheelslip.sil.ecu")
    which = ap.add_mutually_exclusive_group(required=True)
    which.add_argument("--lib", help="the compiled C controller library")
    which.add_argument("--fmu", help="an FMU controller, fmu:PATH[?map=MAP] (needs --ts)")
    which.add_argument("--car", help="the compiled library of a car with more than one motor "
                       "(needs --motors)")
    ap.add_argument("--motors", default="", help="the car's motors, comma separated")
    ap.add_argument("--ts", type=float, help="controller period (s) of an --fmu controller")
    ap.add_argument("--bus", default="virtual")
    ap.add_argument("--port", type=int)
    ap.add_argument("--wheel-radius", type=float, required=True)
    ap.add_argument("--input-timeout", type=float, default=0.0075)
    ap.add_argument("--timeout", type=float, default=3.0)
    ap.add_argument(
        "--freeze-alive-at",
        type=float,
        default=math.inf,
        help="fault injection: from this time (s) on, resend the last command frame",
    )
    a = ap.parse_args(argv)

    import can

    motors = tuple(m for m in a.motors.split(",") if m)
    if a.car is not None:
        from ..codegen.multi import CarController

        ctrl: Any = CarController(a.car, motors)
    elif a.lib is not None:
        from ..codegen import load

        ctrl = load(a.lib)
    else:
        from ..fmi.factory import make_controller

        ctrl = make_controller(a.fmu, {"model": {"Ts": a.ts}})
    ctrl.reset()
    db = load_db(motors)
    inputs = {m.frame_id: db.get_message_by_frame_id(m.frame_id)
              for m in ECU_MESSAGES if m.sender == VEHICLE}
    senders = [Sender(db, m) for m in (motors or (None,))]
    names = [s.name for m in inputs.values() for s in m.signals]
    value = dict.fromkeys(names, math.nan)
    stamp = dict.fromkeys(names, -math.inf)
    bus = open_bus(a.bus, port=a.port)
    try:
        bus.send(clock(TOCK, -1.0))  # ready
        while True:
            msg = bus.recv(timeout=a.timeout)
            if msg is None:
                print(f"ECU: no frame from the simulator for {a.timeout} s; stopping",
                      file=sys.stderr)
                return 3
            fid = msg.arbitration_id
            if fid in inputs:
                try:
                    dec = inputs[fid].decode(bytes(msg.data), decode_choices=False)
                except Exception:  # noqa: S112 - a corrupt frame is a lost frame
                    continue
                for k, v in dec.items():
                    value[k] = float(v)
                    stamp[k] = msg.timestamp
            elif fid == TICK:
                t = clock_time(msg)
                x = {k: value[k] if t - stamp[k] <= a.input_timeout else math.nan for k in names}
                w = np.array([x[f"meas_omega_{p}"] for p in ("FL", "FR", "RL", "RR")])
                m = Measurement(
                    t=t, wheel_speed=w, ax=x["meas_ax"], ay=x["meas_ay"],
                    yaw_rate=x["meas_yaw_rate"], vx_est=a.wheel_radius * 0.5 * (w[0] + w[1]),
                    torque_request=x["torque_request"], brake_pedal=x["brake_pedal"],
                    steering=x["steering"], ground_speed=x["meas_ground_speed"],
                )
                cmd = ctrl.step(m)
                d = ctrl.diagnostics
                torques = cmd.motor_torques if motors else (cmd.motor_torque,)
                for j, snd in enumerate(senders):
                    frozen = t >= a.freeze_alive_at
                    for fid_out, data in snd.frames(torques[j], cmd, d, frozen):
                        bus.send(can.Message(arbitration_id=fid_out, is_extended_id=False,
                                             timestamp=t, data=data))
                bus.send(clock(TOCK, t))
            elif fid == STOP:
                return 0
    except can.CanOperationError as err:
        print(f"ECU: {err}; stopping", file=sys.stderr)
        return 3
    finally:
        bus.shutdown()


if __name__ == "__main__":
    sys.exit(main())
