"""Zenoh network options shared by every node's command line, in one place.

Every process of the distributed fleet takes the same flags::

    --mode {peer,client,router}   default peer
    --connect ENDPOINT            repeatable, e.g. tcp/127.0.0.1:7447
    --listen ENDPOINT             repeatable, e.g. tcp/0.0.0.0:7447
    --config FILE                 a standard Zenoh json5 configuration file
    --multicast-scouting / --no-multicast-scouting   default off
    --signing / --no-signing      MAVLink 2 signing, default on (comms.signing_key says where the key comes from)
    --signing-key-file FILE       the fleet's signing key

:func:`zenoh_config` starts from the file when one is given and lays the flags
given on the command line over it. ``--mode`` and ``--multicast-scouting``
fall back to their defaults (peer, off) only when neither the flag nor the
file sets them. Multicast scouting is off by default because Docker networks
carry no UDP multicast and a test must not discover, or be discovered by,
whatever else runs on the machine.

A bad endpoint, an unreadable or invalid file, or a client with nothing to
connect to raises :class:`NetworkConfigError` with one line naming the flag,
the value and the reason; :func:`open_session` turns a failure to open (a
listen port in use, no router reachable) into :class:`NetworkOpenError`.
"""

from __future__ import annotations

import argparse
import json
import os
import re
from collections.abc import Sequence
from pathlib import Path

import zenoh

MODES = ("peer", "client", "router")
DEFAULT_MODE = "peer"

# Protocols of zenoh's endpoint syntax <protocol>/<address>[?<metadata>][#<config>].
# Those in _HOST_PORT take host:port; the others take a path or device name.
_HOST_PORT_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
_OTHER_PROTOCOLS = ("unixsock-stream", "unixpipe", "serial", "vsock")
PROTOCOLS = _HOST_PORT_PROTOCOLS + _OTHER_PROTOCOLS

_ENDPOINT_RE = re.compile(r"^(?P<proto>[A-Za-z][A-Za-z0-9-]*)/(?P<addr>[^?#]+)(?:\?[^#]*)?(?:#.*)?$")
_HOST_PORT_RE = re.compile(r"^(?P<host>\[[0-9A-Fa-f:.%a-zA-Z]+\]|[^:\[\]/\s]+):(?P<port>[0-9]+)$")


class NetworkConfigError(ValueError):
    """A network flag or Zenoh configuration file that cannot be used; the message is one line."""


class NetworkOpenError(ConnectionError):
    """The Zenoh session could not be opened (port in use, no router reachable, ...)."""


def add_network_arguments(parser: argparse.ArgumentParser, *, signing: bool = True) -> None:
    """Add the Zenoh network flags (see the module docstring) to ``parser``; the signing
    flags too unless ``signing`` is False (a process that sends no MAVLink, the router)."""
    group = parser.add_argument_group("Zenoh network")
    group.add_argument(
        "--mode", choices=MODES, default=None,
        help=f"Zenoh session mode (default: {DEFAULT_MODE}, or the mode of --config)",
    )
    group.add_argument(
        "--connect", metavar="ENDPOINT", action="append", default=None,
        help="endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)",
    )
    group.add_argument(
        "--listen", metavar="ENDPOINT", action="append", default=None,
        help="endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable)",
    )
    group.add_argument(
        "--config", metavar="FILE", default=None,
        help="Zenoh json5 configuration file; the other network flags override it",
    )
    group.add_argument(
        "--multicast-scouting", action=argparse.BooleanOptionalAction, default=None,
        help="discover peers and routers by UDP multicast (default: off, or as --config sets it)",
    )
    if signing:
        sign = parser.add_argument_group("MAVLink 2 signing")
        sign.add_argument(
            "--signing", action=argparse.BooleanOptionalAction, default=True,
            help="sign every frame sent and refuse unsigned or wrongly signed frames (default: on)",
        )
        sign.add_argument(
            "--signing-key-file", metavar="FILE", default=None,
            help="file holding the fleet's key as 64 hex digits (default: $FLEET_SIGNING_KEY_FILE, "
                 "else $FLEET_SIGNING_KEY)",
        )


def zenoh_config(args: argparse.Namespace) -> zenoh.Config:
    """The Zenoh configuration the parsed network flags describe.

    ``args`` needs the attributes :func:`add_network_arguments` adds; missing
    ones count as not given, so a hand-built ``argparse.Namespace`` works too.
    """
    mode = getattr(args, "mode", None)
    connect = getattr(args, "connect", None)
    listen = getattr(args, "listen", None)
    config_file = getattr(args, "config", None)
    multicast = getattr(args, "multicast_scouting", None)

    if mode is not None and mode not in MODES:
        raise NetworkConfigError(f"--mode {mode!r}: expected one of {', '.join(MODES)}")
    connect = [validate_endpoint(e, flag="--connect") for e in connect or []] or None
    listen = [validate_endpoint(e, flag="--listen") for e in listen or []] or None

    config = _load_file(config_file) if config_file is not None else zenoh.Config()

    if mode is None and _get(config, "mode") is None:
        mode = DEFAULT_MODE
    if mode is not None:
        _insert(config, "mode", mode, "--mode")
    if connect is not None:
        _insert(config, "connect/endpoints", connect, "--connect")
    if listen is not None:
        _insert(config, "listen/endpoints", listen, "--listen")
    if multicast is None and _get(config, "scouting/multicast/enabled") is None:
        multicast = False
    if multicast is not None:
        _insert(config, "scouting/multicast/enabled", bool(multicast), "--multicast-scouting")

    effective_mode = _get(config, "mode") or DEFAULT_MODE
    if (effective_mode == "client" and not _get(config, "connect/endpoints")
            and not _get(config, "scouting/multicast/enabled")):
        raise NetworkConfigError(
            "--mode client: needs a router to connect to; give --connect ENDPOINT "
            "(or --multicast-scouting where the network carries multicast)")
    return config


def open_session(config: zenoh.Config) -> zenoh.Session:
    """``zenoh.open(config)``, with a failure turned into one line of :class:`NetworkOpenError`."""
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:
        raise NetworkOpenError(f"cannot open the Zenoh session: {zenoh_reason(exc)}") from None


def validate_endpoint(endpoint: str, *, flag: str = "endpoint") -> str:
    """``endpoint`` unchanged if it is ``<protocol>/<address>[?<metadata>][#<config>]``.

    For tcp, udp, tls, quic and ws the address must be ``host:port`` with a
    port from 0 to 65535 (0, "any free port", only for ``--listen``).
    """
    if not isinstance(endpoint, str):
        raise NetworkConfigError(f"{flag} {endpoint!r}: an endpoint is a string")
    example = "tcp/127.0.0.1:7447"
    match = _ENDPOINT_RE.match(endpoint.strip()) if endpoint.strip() == endpoint else None
    if match is None:
        raise NetworkConfigError(
            f"{flag} {endpoint!r}: expected <protocol>/<address>, for example {example}")
    proto, addr = match["proto"], match["addr"]
    if proto not in PROTOCOLS:
        raise NetworkConfigError(
            f"{flag} {endpoint!r}: unknown protocol {proto!r}, expected one of {', '.join(PROTOCOLS)}")
    if proto in _HOST_PORT_PROTOCOLS:
        hp = _HOST_PORT_RE.match(addr)
        if hp is None:
            raise NetworkConfigError(
                f"{flag} {endpoint!r}: expected {proto}/<host>:<port>, for example {example}")
        port = int(hp["port"])
        lowest = 0 if flag == "--listen" else 1
        if not lowest <= port <= 65535:
            raise NetworkConfigError(
                f"{flag} {endpoint!r}: port {port} is out of range {lowest}..65535")
    # Last word to zenoh's own parser, with its message cleaned up.
    try:
        zenoh.Config().insert_json5("connect/endpoints", json.dumps([endpoint]))
    except zenoh.ZError as exc:
        raise NetworkConfigError(f"{flag} {endpoint!r}: {zenoh_reason(exc)}") from None
    return endpoint


def zenoh_reason(exc: BaseException) -> str:
    """A zenoh error message reduced to one line, without Rust source locations."""
    text = str(exc)
    # Json5Err(Message { msg: "...", location: Some(Location { line: L, column: C }) })
    msg = re.search(r'msg: "((?:[^"\\]|\\.)*)"', text)
    loc = re.search(r"Location \{ line: (\d+), column: (\d+) \}", text)
    pest_loc = re.search(r"-->\s*(\d+):(\d+)", text)
    pest_msg = re.search(r"^\s*=\s*(.+)$", text, re.MULTILINE)
    if msg:
        text = msg.group(1)
    elif pest_msg:
        text = pest_msg.group(1)
        loc = pest_loc
    text = re.sub(r"\s+at\s+\S+\.rs:\d+\.?", "", text)
    text = " ".join(text.split()).rstrip(".")
    if loc:
        text = f"line {loc.group(1)}, column {loc.group(2)}: {text}"
    return text or type(exc).__name__


def _load_file(path: str | os.PathLike[str]) -> zenoh.Config:
    p = Path(path)
    try:
        with p.open("rb"):
            pass
    except OSError as exc:
        raise NetworkConfigError(f"--config {str(path)!r}: cannot read it: {exc.strerror or exc}") from None
    try:
        return zenoh.Config.from_file(str(p))
    except zenoh.ZError as exc:
        raise NetworkConfigError(
            f"--config {str(path)!r}: not a valid Zenoh configuration: {zenoh_reason(exc)}") from None


def _get(config: zenoh.Config, key: str) -> object:
    """The value at ``key`` (None when unset); zenoh answers in JSON text."""
    try:
        return json.loads(config.get_json(key))
    except zenoh.ZError:
        return None


def _insert(config: zenoh.Config, key: str, value: bool | str | Sequence[str], flag: str) -> None:
    try:
        config.insert_json5(key, json.dumps(value))
    except zenoh.ZError as exc:
        raise NetworkConfigError(f"{flag} {value!r}: {zenoh_reason(exc)}") from None
