"""What every fleet process shares: its Zenoh session and bus, its MAVLink 2
signing (the key of its ``--signing`` flags, see comms.signing_key), its
heartbeat, and a clean stop on SIGINT/SIGTERM.

Each process's ``main`` parses its flags (with :func:`comms.network.add_network_arguments`),
opens a :class:`ProcessBus`, runs its loop until :attr:`ProcessBus.stopping` and prints its closing
report (:func:`print_closing_report`) before the bus closes.
"""

from __future__ import annotations

import argparse
import json
import signal
import threading
import time
from collections.abc import Mapping

from pymavlink.dialects.v20 import common as mavlink2

from comms import cli, keys
from comms.network import open_session, zenoh_config
from comms.signing_key import signing_key
from comms.validation import MessageBounds, RejectedMessage
from comms.wire import FleetWire, HeartbeatMsg
from comms.zenoh_bus import ZenohBus

MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4
MAV_STATE_CRITICAL = 5
MAV_AUTOPILOT_GENERIC = mavlink2.MAV_AUTOPILOT_GENERIC  # a vehicle's HEARTBEAT (comms.modes: honest, not ArduPilot)
MAV_AUTOPILOT_INVALID = mavlink2.MAV_AUTOPILOT_INVALID  # every other process: no autopilot, as MAVLink asks of a GCS
HEARTBEAT_PERIOD_S = 1.0


VEHICLE_DEADLINE_MS = 500.0
PHYSICS_DEADLINE_MS = 2 * VEHICLE_DEADLINE_MS  # a vehicle that waited its whole deadline still makes the tick


def print_closing_report(report: Mapping[str, object]) -> None:
    """The process's closing report, one JSON line on stdout: what the launcher waits for and puts in
    metrics.json. Printed once the loop is over and before the bus and its Zenoh session close, since the
    close can take longer than the launcher waits: under load a physics process ended its loop at the stop
    (its last state is in the tlog), then printed nothing in the launcher's 10 s, and a finished run lost
    its counters. The launcher kills a process that reported and then does not exit."""
    print(json.dumps(report), flush=True)


def add_clock_arguments(parser: argparse.ArgumentParser, waits_for: str,
                        deadline_ms: float = VEHICLE_DEADLINE_MS) -> None:
    """--fleet-id and the clock flags every fleet process takes; ``waits_for`` names what lockstep waits for."""
    parser.add_argument("--fleet-id", type=cli.fleet_id, default="demo",
                        help="fleet id in the key expressions (default: %(default)s)")
    clock = parser.add_mutually_exclusive_group()
    clock.add_argument("--lockstep", action="store_true", default=True, help="lockstep clock (the default)")
    clock.add_argument("--realtime", action="store_true", help="real-time clock")
    parser.add_argument("--speed", type=cli.positive_float, default=1.0,
                        help="real-time speed factor (default: %(default)s)")
    parser.add_argument("--deadline-ms", type=cli.nonnegative_float, default=deadline_ms,
                        help=f"lockstep: wall time to wait for {waits_for} (default: %(default)s)")


class ProcessBus:
    """One process on the fleet network: session, bus, heartbeat at 1 Hz, stop flag.

    Its HEARTBEAT carries ``autopilot`` (MAV_AUTOPILOT_INVALID unless a vehicle says GENERIC), and the
    ``system_status``, ``custom_mode`` and ``base_mode`` the process last set.

    What it receives is decoded by a :class:`FleetWire` with ``bounds`` (the
    scenario's ``[plausibility]``); refused messages count as ``rejected``.
    """

    def __init__(self, args: argparse.Namespace, fleet_id: str, source_system: int,
                 vehicle_kinds: Mapping[int, str], mav_type: int, bounds: MessageBounds = MessageBounds(),
                 autopilot: int = MAV_AUTOPILOT_INVALID) -> None:
        self.fleet_id = fleet_id
        self.sysid = source_system
        self.mav_type = mav_type
        self.autopilot = autopilot
        self.system_status = MAV_STATE_STANDBY
        self.custom_mode = 0
        self.base_mode = 0  # no mode; a vehicle sets comms.modes.base_mode
        self.stopping = threading.Event()
        self.wire = FleetWire(source_system, vehicle_kinds, signing_key(args), bounds=bounds)
        self.session = open_session(zenoh_config(args))
        self.bus = ZenohBus(self.session, self.wire.encode, self.wire.decode, rejected=(RejectedMessage,))
        self._heartbeat_key = keys.vehicle_key(fleet_id, source_system, keys.HEARTBEAT)
        self._last_heartbeat = -HEARTBEAT_PERIOD_S
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, frame: object) -> None:
        self.stopping.set()

    def heartbeat(self, force: bool = False) -> None:
        """Publish a HEARTBEAT when one is due (every second of wall time)."""
        now = time.monotonic()
        if force or now - self._last_heartbeat >= HEARTBEAT_PERIOD_S:
            self._last_heartbeat = now
            self.bus.publish(self._heartbeat_key, HeartbeatMsg(self.sysid, self.mav_type, self.system_status,
                                                               self.custom_mode, self.base_mode, self.autopilot))

    def signing_report(self) -> dict:
        """Whether this process signs, the frames its verifier refused per reason, and how many it let in
        unsigned (RADIO_STATUS from a radio component)."""
        return {"enabled": self.wire.signed, "rejected": self.wire.rejections(),
                "accepted_unsigned": self.wire.accepted_unsigned()}

    def close(self) -> None:
        self.bus.close()
        self.session.close()

    def __enter__(self) -> ProcessBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
