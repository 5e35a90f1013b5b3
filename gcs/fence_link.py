"""Fence mission-protocol transfers to several vehicles over the bus, serviced
without blocking (so the GCS mission keeps streaming while an upload runs)."""

from __future__ import annotations

import time

from comms import keys
from comms.mission_protocol import FenceDownloader, FenceUploader
from comms.runtime import ProcessBus
from comms.wire import COMPONENT_ID

Machine = FenceUploader | FenceDownloader


class FenceTransfers:
    def __init__(self, proc: ProcessBus, fleet_id: str) -> None:
        self.proc = proc
        self.fleet_id = fleet_id
        self.replies = proc.bus.subscribe(keys.every_vehicle(fleet_id, keys.MISSION_REPLY))
        self.machines: dict[int, Machine] = {}

    def machine(self, cls: type[Machine], sysid: int, timeout_s: float) -> Machine:
        """A protocol machine from this process to vehicle ``sysid`` (the wire sends as COMPONENT_ID)."""
        return cls(self.proc.sysid, COMPONENT_ID, sysid, COMPONENT_ID, timeout_s=timeout_s)

    def begin(self, sysid: int, machine: Machine, first: list) -> None:
        self.machines[sysid] = machine
        self._send(sysid, first)

    @property
    def active(self) -> bool:
        return any(m.active for m in self.machines.values())

    def service(self, now_s: float | None = None) -> None:
        """Answer what arrived and re-send what timed out."""
        now = time.monotonic() if now_s is None else now_s
        for msg in self.replies.drain():
            machine = self.machines.get(msg.get_srcSystem())
            if machine is not None:
                self._send(msg.get_srcSystem(), machine.handle(msg, now))
        for sysid, machine in self.machines.items():
            self._send(sysid, machine.poll(now))

    def run_until_done(self, deadline_s: float) -> None:
        """Service (waiting on replies) until every machine is done or failed, or the deadline."""
        deadline = time.monotonic() + deadline_s
        while self.active and time.monotonic() < deadline:
            self.replies.wait(lambda pending: len(pending) > 0, 0.1)
            self.service()

    def close(self) -> None:
        self.replies.close()

    def _send(self, sysid: int, msgs: list) -> None:
        key = keys.vehicle_key(self.fleet_id, sysid, keys.MISSION)
        for msg in msgs:
            self.proc.bus.publish(key, msg)
