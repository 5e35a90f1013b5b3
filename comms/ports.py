"""A free port on the loopback, TCP and UDP alike, for a listener to be started soon after (a router, a
bridge's TCP or UDP end, a viewer).

Drawn at random from below the kernel's ephemeral range, not by binding port
0: a port the kernel handed out for a port-0 bind and took back is among the
next it hands to another port-0 bind or to an outgoing connection's source,
so two processes choosing ports seconds before their listeners start (the
suite's two workers, a launcher and a fleet beside it) were given the same
one, and the later listener found it taken (seen: a bridge's TCP port, in
use by the time it bound, under the suite's load).
"""

from __future__ import annotations

import random
import socket
from pathlib import Path

PORT_FLOOR = 20000  # above the ports services and tools listen on by default (7447, 5760, 9090, 9876, 14550)
PORT_RANGE_FILE = Path("/proc/sys/net/ipv4/ip_local_port_range")
DEFAULT_EPHEMERAL_LOW = 32768  # Linux's default
DRAWS = 64

_draw = random.SystemRandom()  # unaffected by a caller's random.seed, and distinct in every forked process


def ephemeral_low() -> int:
    """The lowest port of the kernel's ephemeral range (Linux's default where it cannot be read)."""
    try:
        return int(PORT_RANGE_FILE.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return DEFAULT_EPHEMERAL_LOW


def _bindable(port: int) -> bool:
    """Whether a TCP and a UDP socket can both bind ``port`` on 127.0.0.1 now."""
    for kind in (socket.SOCK_STREAM, socket.SOCK_DGRAM):
        with socket.socket(socket.AF_INET, kind) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return False
    return True


def free_port() -> int:
    """A port nothing listens on or is bound to on 127.0.0.1 now, over TCP or UDP."""
    low = ephemeral_low()
    if low - PORT_FLOOR >= 1000:
        for _ in range(DRAWS):
            port = _draw.randrange(PORT_FLOOR, low)
            if _bindable(port):
                return port
    with socket.socket() as s:  # no room below the ephemeral range, or all of it taken: the kernel's choice
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
