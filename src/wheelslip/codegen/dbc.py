"""The ECU's CAN database: one description (:data:`ECU_MESSAGES`) from which the DBC file is
written (``export-c --dbc``, ``sil``), the simulator side packs and unpacks (cantools) and the C
pack/unpack sources are generated (cantools' C generator). Signal names are our channel names, so
a CAN log of this bus replays without a map. See docs/sil.md."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

#: Node names: the car's sensors and driver inputs, and the slip-control ECU.
VEHICLE, ECU = "Vehicle", "SlipECU"


@dataclass(frozen=True)
class Sig:
    """One signal, little endian: physical = raw * scale + offset, in ``unit``."""

    name: str
    start: int  #: first bit
    length: int  #: bits
    signed: bool
    scale: float
    minimum: float
    maximum: float
    unit: str
    comment: str
    offset: float = 0.0
    choices: tuple[tuple[int, str], ...] = ()


@dataclass(frozen=True)
class Msg:
    """One frame (8 bytes, standard id) sent every ``cycle_ms`` by ``sender``."""

    frame_id: int
    name: str
    sender: str
    cycle_ms: int
    signals: tuple[Sig, ...]
    comment: str


def _ws(p: str, start: int) -> Sig:
    return Sig(f"meas_omega_{p}", start, 16, True, 0.02, -655.36, 655.34, "rad/s",
               f"wheel speed {p}")


#: Alive counter and checksum of the command frame (bits 52..55: byte 6 high nibble; byte 7).
ALIVE = Sig("alive_counter", 52, 4, False, 1, 0, 15, "", "+1 mod 16 every frame")
CHECKSUM = Sig("checksum", 56, 8, False, 1, 0, 255, "",
               "0xFF ^ (sum of bytes 0..6 + frame id low byte) mod 256")

ECU_MESSAGES: tuple[Msg, ...] = (
    Msg(0x100, "WheelSpeeds", VEHICLE, 5,
        (_ws("FL", 0), _ws("FR", 16), _ws("RL", 32), _ws("RR", 48)), "the four wheel speeds"),
    Msg(0x110, "IMU", VEHICLE, 5, (
        Sig("meas_ax", 0, 16, True, 0.002, -65.536, 65.534, "m/s^2", "longitudinal acceleration"),
        Sig("meas_ay", 16, 16, True, 0.002, -65.536, 65.534, "m/s^2", "lateral acceleration"),
        Sig("meas_yaw_rate", 32, 16, True, 0.0002, -6.5536, 6.5534, "rad/s", "yaw rate"),
    ), "inertial measurement unit"),
    Msg(0x120, "DriverInputs", VEHICLE, 5, (
        Sig("torque_request", 0, 16, True, 0.1, -3276.8, 3276.7, "N m",
            "driver's motor torque request"),
        Sig("steering", 16, 16, True, 0.0001, -3.2768, 3.2767, "rad", "road-wheel steering"),
    ), "driver's torque request and steering"),
    Msg(0x130, "BrakePressure", VEHICLE, 5, (
        Sig("brake_pedal", 0, 16, False, 0.00002, 0.0, 1.3107, "-",
            "hydraulic brake demand, fraction of full pressure"),
    ), "hydraulic brake demand"),
    Msg(0x140, "GroundSpeed", VEHICLE, 5, (
        Sig("meas_ground_speed", 0, 16, True, 0.005, -163.84, 163.835, "m/s",
            "vehicle speed at the centre of gravity"),
    ), "ground-speed sensor: sent only by a car that has one (no frame: no reading)"),
    Msg(0x200, "TorqueCommand", ECU, 5, (
        Sig("motor_torque_cmd", 0, 16, True, 0.1, -3276.8, 3276.7, "N m", "motor torque command"),
        Sig("ctrl_active", 16, 1, False, 1, 0, 1, "", "slip control overrides the driver"),
        Sig("mode", 17, 2, False, 1, 0, 3, "", "supervisor mode",
            choices=((0, "driver"), (1, "active"), (2, "hold"), (3, "fault"))),
        ALIVE, CHECKSUM,
    ), "the ECU's command to the inverter"),
    Msg(0x210, "SlipStatus", ECU, 5, (
        Sig("kappa_ref", 0, 16, True, 0.00001, -0.32768, 0.32767, "-", "slip reference"),
        Sig("kappa_hat", 16, 16, True, 0.00001, -0.32768, 0.32767, "-",
            "optimal-slip estimate (ESC)"),
        Sig("esc_enabled", 32, 1, False, 1, 0, 1, "", "the ESC is adapting kappa_hat"),
        Sig("fault_code", 40, 16, False, 1, 0, 65535, "",
            "latched diagnostic code, a bit per WHEELSLIP_FAULT_<NAME> (docs/faults.md)"),
    ), "slip reference, optimal-slip estimate, ESC state, diagnostic code"),
)


#: The command and status frames of a car with more than one motor: motor ``j``'s at these ids
#: plus ``j`` (its signals named as the simulator records that motor's channels).
MOTOR_COMMAND_ID, MOTOR_STATUS_ID = 0x200, 0x210
MAX_MOTORS = 16


def ecu_messages(motors: tuple[str, ...] = ()) -> tuple[Msg, ...]:
    """The bus of a car's ECU: :data:`ECU_MESSAGES` for a one-motor car (``motors`` empty);
    for a car with more than one motor the same inputs and, per motor ``m`` (in the plant's
    motor order), ``TorqueCommand_m`` (``ctrl_m_torque_cmd``, ``ctrl_m_active``,
    ``ctrl_m_mode_id``, alive counter, checksum) and ``SlipStatus_m``."""
    if not motors:
        return ECU_MESSAGES
    if len(motors) > MAX_MOTORS:
        raise ValueError(f"motors: expected at most {MAX_MOTORS}, got {len(motors)}")
    inputs = tuple(m for m in ECU_MESSAGES if m.sender == VEHICLE)
    cmd = next(m for m in ECU_MESSAGES if m.name == "TorqueCommand")
    slip = next(m for m in ECU_MESSAGES if m.name == "SlipStatus")
    out = []
    for j, name in enumerate(motors):
        for base, frame_id in ((cmd, MOTOR_COMMAND_ID + j), (slip, MOTOR_STATUS_ID + j)):
            sigs = tuple(replace(s, name=command_signal(name, s.name),
                                 comment=f"motor {name}: {s.comment}")
                         if s not in (ALIVE, CHECKSUM) else s for s in base.signals)
            out.append(Msg(frame_id, f"{base.name}_{name}", ECU, base.cycle_ms, sigs,
                           f"motor {name}: {base.comment}"))
    return inputs + tuple(out)


def command_signal(motor: str | None, what: str) -> str:
    """The name of a command or status frame's signal ``what`` (``motor_torque_cmd``,
    ``ctrl_active``, ``mode``, ``kappa_ref``, ...) for ``motor`` (None: a one-motor car)."""
    if motor is None:
        return what
    return f"ctrl_{motor}_{_MOTOR_CHANNEL.get(what, what)}"


#: A one-motor frame's signals whose per-motor channel is named otherwise.
_MOTOR_CHANNEL = {"motor_torque_cmd": "torque_cmd", "ctrl_active": "active", "mode": "mode_id"}


class MotorFrames:
    """A motor's command and status frames in a cantools ``db`` (:func:`load_db`; ``motor``
    None: the one-motor car's): ``cmd``, ``slip``, ``sig[what]`` the signal name of each of
    the one-motor frames' signals (:func:`command_signal`) and ``diag(what)`` the name of
    the controller's diagnostic ``what`` for this motor (``<motor>_what``)."""

    def __init__(self, db, motor: str | None) -> None:
        tail = "" if motor is None else f"_{motor}"
        self.motor = motor
        self.cmd = db.get_message_by_name("TorqueCommand" + tail)
        self.slip = db.get_message_by_name("SlipStatus" + tail)
        base = next(m for m in ECU_MESSAGES if m.name == "TorqueCommand").signals + next(
            m for m in ECU_MESSAGES if m.name == "SlipStatus").signals
        self.sig = {s.name: command_signal(motor, s.name) for s in base}
        self._prefix = "" if motor is None else f"{motor}_"

    def diag(self, what: str) -> str:
        return self._prefix + what


#: Signals of sensors a car may lack: their frame is sent only with a reading.
OPTIONAL_SIGNALS = frozenset({"meas_ground_speed"})
GROUND_FRAME = "GroundSpeed"  #: the ground-speed sensor's frame


def checksum(data: bytes, frame_id: int) -> int:
    """The command frame's checksum: ``0xFF ^ ((sum(data[0:7]) + (frame_id & 0xFF)) & 0xFF)``."""
    return 0xFF ^ ((sum(data[:7]) + (frame_id & 0xFF)) & 0xFF)


def _g(x: float) -> str:
    return f"{x:.12g}"


def dbc_text(messages: tuple[Msg, ...] = ECU_MESSAGES) -> str:
    """The DBC file of ``messages`` (Vector DBC syntax; cycle times as GenMsgCycleTime)."""
    lines = ['VERSION "wheelslip ECU"', "", "NS_ :", "", "BS_:", "", f"BU_: {VEHICLE} {ECU}", ""]
    for m in messages:
        other = ECU if m.sender == VEHICLE else VEHICLE
        lines.append(f"BO_ {m.frame_id} {m.name}: 8 {m.sender}")
        for s in m.signals:
            sign = "-" if s.signed else "+"
            lines.append(
                f" SG_ {s.name} : {s.start}|{s.length}@1{sign} ({_g(s.scale)},"
                f'{_g(s.offset)}) [{_g(s.minimum)}|{_g(s.maximum)}] "{s.unit}" {other}'
            )
        lines.append("")
    for m in messages:
        lines.append(f'CM_ BO_ {m.frame_id} "{m.comment}";')
        lines.extend(f'CM_ SG_ {m.frame_id} {s.name} "{s.comment}";' for s in m.signals)
    lines += ['BA_DEF_ BO_ "GenMsgCycleTime" INT 0 10000;', 'BA_DEF_DEF_ "GenMsgCycleTime" 0;']
    lines.extend(f'BA_ "GenMsgCycleTime" BO_ {m.frame_id} {m.cycle_ms};' for m in messages)
    for m in messages:
        for s in m.signals:
            if s.choices:
                vals = " ".join(f'{k} "{v}"' for k, v in s.choices)
                lines.append(f"VAL_ {m.frame_id} {s.name} {vals} ;")
    return "\n".join(lines) + "\n"


def write_dbc(out: Path, name: str = "wheelslip_ecu", motors: tuple[str, ...] = ()) -> Path:
    """Write ``out/NAME.dbc`` (the bus of :func:`ecu_messages` of ``motors``), return its path."""
    path = Path(out) / f"{name}.dbc"
    path.write_text(dbc_text(ecu_messages(motors)))
    return path


def load_db(motors: tuple[str, ...] = ()):
    """The description as a cantools database (parsed from :func:`dbc_text`)."""
    import cantools

    return cantools.database.load_string(dbc_text(ecu_messages(motors)),
                                         database_format="dbc")


def log_frames(t, channels, path: Path) -> Path:
    """Write the ECU input frames of a run (``channels`` in SI, stamped ``t`` in s, every 5 ms
    frame encoded with the DBC's scaling, values clipped to its ranges) as a CAN log that
    python-can writes by suffix (.log candump, .asc, .blf); a frame of an
    :data:`OPTIONAL_SIGNALS` channel only where the run has a finite value."""
    import can
    import numpy as np

    db = load_db()
    msgs = [db.get_message_by_frame_id(m.frame_id) for m in ECU_MESSAGES if m.sender == VEHICLE]
    with can.Logger(str(path)) as log:
        for k, tk in enumerate(np.asarray(t, float)):
            for m in msgs:
                if any(s.name not in channels or not math.isfinite(channels[s.name][k])
                       for s in m.signals if s.name in OPTIONAL_SIGNALS):
                    continue  # a sensor the car lacks, or no reading: no frame
                vals = {s.name: min(max(float(channels[s.name][k]), s.minimum), s.maximum)
                        for s in m.signals}
                log.on_message_received(can.Message(
                    timestamp=float(tk), arbitration_id=m.frame_id, is_extended_id=False,
                    data=m.encode(vals), channel="vcan0"))
    return path


def write_c_packers(out: Path, name: str = "wheelslip_ecu", motors: tuple[str, ...] = ()
                    ) -> tuple[Path, Path]:
    """cantools' generated C pack/unpack sources of the DBC: ``out/NAME.h``, ``out/NAME.c``."""
    from cantools.database.can.c_source import generate

    header, source, _, _ = generate(load_db(motors), name, f"{name}.h", f"{name}.c",
                                    f"{name}_fuzzer.c")
    h, c = Path(out) / f"{name}.h", Path(out) / f"{name}.c"
    h.write_text(_undated(header))
    c.write_text(_undated(source))
    return h, c


def _undated(text: str) -> str:
    """cantools' output without the time of generation in its banner, so that an export is
    the same file for the same controller (reproducible builds; the version stays)."""
    return re.sub(r"(generated by cantools version \S+?)\.? [A-Z][a-z]{2} .*?\d{4}\.", r"\1.",
                  text, count=1)
