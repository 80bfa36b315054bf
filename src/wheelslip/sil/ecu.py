"""The ECU process of ``wheelslip sil``: the exported C controller (ctypes), or an FMU
controller (FMPy), behind the bus.

``python -m wheelslip.sil.ecu --lib LIB --bus virtual --port P --wheel-radius R`` (or
``--fmu fmu:PATH --ts TS`` in place of ``--lib``). Frames are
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

import numpy as np

from ..codegen.dbc import ECU_MESSAGES, VEHICLE, checksum, load_db
from ..signals import Measurement
from .protocol import STOP, TICK, TOCK, clock, clock_time, open_bus


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="wheelslip.sil.ecu")
    which = ap.add_mutually_exclusive_group(required=True)
    which.add_argument("--lib", help="the compiled C controller library")
    which.add_argument("--fmu", help="an FMU controller, fmu:PATH[?map=MAP] (needs --ts)")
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

    if a.lib is not None:
        from ..codegen import load

        ctrl = load(a.lib)
    else:
        from ..fmi.factory import make_controller

        ctrl = make_controller(a.fmu, {"model": {"Ts": a.ts}})
    ctrl.reset()
    db = load_db()
    inputs = {m.frame_id: db.get_message_by_frame_id(m.frame_id)
              for m in ECU_MESSAGES if m.sender == VEHICLE}
    cmd_msg = db.get_message_by_name("TorqueCommand")
    slip_msg = db.get_message_by_name("SlipStatus")
    names = [s.name for m in inputs.values() for s in m.signals]
    value = dict.fromkeys(names, math.nan)
    stamp = dict.fromkeys(names, -math.inf)
    bus = open_bus(a.bus, port=a.port)
    alive = 0
    last_cmd: bytes | None = None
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
                if t >= a.freeze_alive_at and last_cmd is not None:
                    raw = last_cmd  # a hung task: the same frame again, counter not moving
                else:
                    alive = (alive + 1) % 16
                    buf = bytearray(cmd_msg.encode({
                        "motor_torque_cmd": min(max(cmd.motor_torque, -3276.8), 3276.7)
                        if math.isfinite(cmd.motor_torque) else 0.0,
                        "ctrl_active": int(cmd.active), "mode": int(d.get("mode_id", 0)),
                        "alive_counter": alive, "checksum": 0}))
                    buf[7] = checksum(bytes(buf), cmd_msg.frame_id)
                    raw = bytes(buf)
                    last_cmd = raw
                clip = lambda v: min(max(v, -0.32768), 0.32767) if math.isfinite(v) else 0.0  # noqa: E731
                for fid_out, data in (
                    (cmd_msg.frame_id, raw),
                    (
                        slip_msg.frame_id,
                        slip_msg.encode(
                            {
                                "kappa_ref": clip(cmd.kappa_ref),
                                "kappa_hat": clip(d.get("kappa_hat", 0.0)),
                                "esc_enabled": int(d.get("esc_enabled", 0)),
                                "fault_code": int(d.get("fault_code", 0)) & 0xFFFF,
                            }
                        ),
                    ),
                ):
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
