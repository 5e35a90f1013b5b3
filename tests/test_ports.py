"""comms.ports.free_port: a port below the kernel's ephemeral range, bindable now over TCP and UDP, different
from call to call."""

from __future__ import annotations

import socket

from comms import ports
from comms.ports import PORT_FLOOR, ephemeral_low, free_port


def test_a_free_port_is_below_the_ephemeral_range_and_a_listener_can_take_it():
    port = free_port()
    assert PORT_FLOOR <= port < ephemeral_low()
    with socket.create_server(("127.0.0.1", port)) as listener:
        assert listener.getsockname()[1] == port


def test_successive_ports_are_not_the_same_one_handed_out_again():
    """What binding port 0 and closing did: the kernel gives the port it took back to the next caller. Fifty
    draws from the 12,768 ports below Linux's default range: at most a couple alike (birthday bound ~0.1)."""
    drawn = [free_port() for _ in range(50)]
    assert len(set(drawn)) >= 48


def test_a_port_taken_is_drawn_again_and_without_room_the_kernel_chooses(monkeypatch):
    kernel_low = ephemeral_low()
    candidate = next(p for p in range(23456, 24456) if ports._bindable(p))
    with socket.create_server(("127.0.0.1", 0)) as taken:
        busy = taken.getsockname()[1]
        draws = iter([busy, busy, candidate])
        monkeypatch.setattr(ports._draw, "randrange", lambda lo, hi: next(draws))
        monkeypatch.setattr(ports, "ephemeral_low", lambda: 60000)
        assert free_port() == candidate
    monkeypatch.setattr(ports, "ephemeral_low", lambda: PORT_FLOOR + 10)  # no room below the range
    port = free_port()
    assert port >= kernel_low  # the kernel's own choice, from its ephemeral range
    with socket.create_server(("127.0.0.1", port)):
        pass


def test_a_port_a_udp_socket_holds_is_not_handed_out(monkeypatch):
    """The bridge's tests take UDP ports from it too: a port bound over UDP only is as taken as a TCP one."""
    candidate = next(p for p in range(24456, 25456) if ports._bindable(p))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as held:
        held.bind(("127.0.0.1", 0))
        busy = held.getsockname()[1]
        draws = iter([busy, candidate])
        monkeypatch.setattr(ports._draw, "randrange", lambda lo, hi: next(draws))
        monkeypatch.setattr(ports, "ephemeral_low", lambda: 60000)
        assert free_port() == candidate
