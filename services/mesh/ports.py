"""A loopback port free at the time of asking, for a mesh (TCP) or a MAVLink link (UDP).

The OS picks it (bind to port 0); the socket is closed before the caller binds the port itself,
so another process could take it in between: good enough for tests, benchmarks and `harpia run`
on one machine, which is all that uses it.
"""

from __future__ import annotations

import socket


def _free(kind: socket.SocketKind) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_port() -> int:
    """A free loopback TCP port (a Zenoh router's endpoint)."""
    return _free(socket.SOCK_STREAM)


def free_udp_port() -> int:
    """A free loopback UDP port (a MAVLink link)."""
    return _free(socket.SOCK_DGRAM)
