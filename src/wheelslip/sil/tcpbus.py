"""A python-can bus between two processes over one TCP connection bound to 127.0.0.1.

python-can's ``virtual`` interface connects buses inside one process only, and this machine has no
SocketCAN ``vcan``; :class:`TcpBus` is the loopback bridge (never another address, never
multicast). Every frame is 22 bytes on the stream: ``<d I B B 8s`` = timestamp (s), arbitration
id, DLC, flags (bit 0: extended id), data padded to 8 bytes. Two nodes, so what one sends the
other receives, as on a two-node CAN bus.
"""

from __future__ import annotations

import socket
import struct

import can

FRAME = struct.Struct("<dIBB8s")
LOOPBACK = "127.0.0.1"


def listen() -> tuple[socket.socket, int]:
    """A listening socket on 127.0.0.1 and its (ephemeral) port."""
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.bind((LOOPBACK, 0))
    srv.listen(1)
    return srv, srv.getsockname()[1]


class TcpBus(can.BusABC):
    """One end of the loopback bridge: ``TcpBus(sock=connected)`` or ``TcpBus(port=P)``
    (connects to 127.0.0.1:P within ``connect_timeout`` s). ``recv`` raises
    :class:`can.CanOperationError` when the other end has closed."""

    def __init__(self, channel=None, *, sock: socket.socket | None = None, port: int | None = None,
                 connect_timeout: float = 5.0, **kwargs) -> None:
        if sock is None:
            if port is None:
                raise ValueError("TcpBus: expected sock= or port=")
            sock = socket.create_connection((LOOPBACK, port), timeout=connect_timeout)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock = sock
        self._buf = bytearray()
        self.channel_info = f"tcp {LOOPBACK}:{sock.getpeername()[1]}"
        super().__init__(channel=channel or self.channel_info, **kwargs)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        data = bytes(msg.data).ljust(8, b"\0")
        try:
            self._sock.sendall(FRAME.pack(msg.timestamp, msg.arbitration_id, msg.dlc,
                                      1 if msg.is_extended_id else 0, data))
        except OSError as err:
            raise can.CanOperationError(f"bus connection lost ({err})") from None

    def _recv_internal(self, timeout: float | None):
        while len(self._buf) < FRAME.size:
            self._sock.settimeout(timeout)
            try:
                chunk = self._sock.recv(65536)
            except TimeoutError:
                return None, False
            except OSError as err:
                raise can.CanOperationError(f"bus connection lost ({err})") from None
            if not chunk:
                raise can.CanOperationError("the other end closed the bus")
            self._buf += chunk
        ts, fid, dlc, flags, data = FRAME.unpack_from(self._buf)
        del self._buf[: FRAME.size]
        msg = can.Message(timestamp=ts, arbitration_id=fid, is_extended_id=bool(flags & 1),
                          dlc=dlc, data=data[:dlc])
        return msg, False

    def shutdown(self) -> None:
        super().shutdown()
        try:
            self._sock.close()
        except OSError:
            pass
