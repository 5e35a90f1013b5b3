"""The link model of a run: every receiver's inbound links, and their report in metrics.json."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from comms.link_plan import LinkPlan, NodeLinks, merge_reports, stream_totals
from comms.messages import Message, VehicleCommand
from comms.wire import GCS_SYSID, PHYSICS_SYSID, RECORDER_SYSID, FleetWire
from fleet.link_rates import scenario_link_plan
from fleet.scenario import Scenario


_RECENT_LIMIT = 512


class FrameSizer:
    """The MAVLink 2 frame length of a message, in bytes, as the fleet's wire sends it."""

    def __init__(self, wire: FleetWire) -> None:
        self._wire = wire
        self._size = wire.codec.frame_size
        self._recent: dict[int, tuple[Message, int]] = {}  # id -> (message kept alive, size)

    def __call__(self, message: Message) -> int:
        """Sized once for every receiver of one published message (remembered by identity, briefly)."""
        hit = self._recent.get(id(message))
        if hit is not None and hit[0] is message:
            return hit[1]
        if isinstance(message, VehicleCommand):
            size = len(self._wire.encode(message))
        else:
            size = self._size(message)
        if len(self._recent) >= _RECENT_LIMIT:
            self._recent.clear()
        self._recent[id(message)] = (message, size)
        return size


class FleetLinks:
    """One :class:`NodeLinks` per receiving node of a fleet, built on first use."""

    def __init__(self, plan: LinkPlan, size_of: FrameSizer) -> None:
        self.plan = plan
        self.size_of = size_of
        self._receivers: dict[int, NodeLinks] = {}

    def receiver(self, sysid: int) -> NodeLinks:
        node = self._receivers.get(sysid)
        if node is None:
            node = NodeLinks(self.plan, sysid, self.size_of, PHYSICS_SYSID, GCS_SYSID)
            self._receivers[sysid] = node
        return node

    def reports(self) -> list[dict[str, dict[str, Any]]]:
        return [n.report() for n in self._receivers.values()]


def frame_sizer(s: Scenario) -> FrameSizer:
    return FrameSizer(FleetWire(RECORDER_SYSID, {v.sysid: v.kind for v in s.vehicles}))


def fleet_links(s: Scenario, seed: int) -> FleetLinks | None:
    """The run's links, or None when the scenario's link model is off (every link perfect, no outage)."""
    plan = scenario_link_plan(s, seed)
    return FleetLinks(plan, frame_sizer(s)) if plan.enabled else None


def node_links(s: Scenario, seed: int, receiver_sysid: int) -> NodeLinks | None:
    """One process's inbound links (the distributed run), or None when the link model is off."""
    links = fleet_links(s, seed)
    return None if links is None else links.receiver(receiver_sysid)


def links_report(reports: Iterable[Mapping[str, dict[str, Any]]], sim_time_s: float) -> dict[str, Any]:
    """``links`` (one entry per stream class and directed link, ``stream:sender->receiver``)
    and ``link_streams`` (their totals per stream class)."""
    links = merge_reports(reports)
    return {"links": links, "link_streams": stream_totals(links, sim_time_s)}
