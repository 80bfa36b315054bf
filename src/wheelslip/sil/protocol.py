"""What goes over the SIL bus besides the DBC's frames: the simulator's clock.

Every controller period the simulator sends the period's input frames, then ``TICK`` (id 0x7F0,
data: the simulated time as a little-endian double, s); the ECU steps once on each tick with the
latest value of every signal and answers its output frames, then ``TOCK`` (0x7F1, the same time).
``STOP`` (0x7F2) ends the ECU. Ticks are the lock-step clock of the simulation, not bus traffic:
they are never lost or delayed (docs/sil.md).
"""

from __future__ import annotations

import struct

import can

TICK, TOCK, STOP = 0x7F0, 0x7F1, 0x7F2
CLOCK_IDS = (TICK, TOCK, STOP)


def clock(frame_id: int, t: float) -> can.Message:
    """A clock frame stamped ``t`` (s)."""
    return can.Message(arbitration_id=frame_id, is_extended_id=False, timestamp=t,
                       data=struct.pack("<d", t))


def clock_time(msg: can.Message) -> float:
    """The simulated time (s) a clock frame carries."""
    return struct.unpack("<d", bytes(msg.data[:8]))[0]


def open_bus(spec: str, *, port: int | None = None, sock=None) -> can.BusABC:
    """``virtual`` (the loopback TCP bridge, :class:`~wheelslip.sil.tcpbus.TcpBus`) or
    ``socketcan:CHANNEL`` (python-can's SocketCAN, e.g. ``socketcan:vcan0``)."""
    if spec == "virtual":
        from .tcpbus import TcpBus

        return TcpBus(sock=sock, port=port)
    if spec.startswith("socketcan:"):
        return can.Bus(interface="socketcan", channel=spec.split(":", 1)[1],
                       receive_own_messages=False)
    raise ValueError(spec)
