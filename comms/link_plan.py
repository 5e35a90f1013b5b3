"""Which link model each message of the fleet crosses, and the filter a receiver applies.

Every message a node receives belongs to one **stream class** and comes from
one sender, so it crosses the directed link (class, sender -> receiver):

=========== ====================== ===========================================
class       sender -> receiver     messages
=========== ====================== ===========================================
state       physics -> vehicle     UsvStateMsg, UavStateMsg (on-board sensors)
actuator    vehicle -> physics     ActuatorCommand (on-board actuators)
neighbour   vehicle -> vehicle     PositionBroadcast
leader      GCS -> vehicle         LeaderSetpoint
command     GCS -> vehicle         VehicleCommand (COMMAND_LONG)
=========== ====================== ===========================================

A perfect link that no outage touches is passed through and not modelled (nor
reported). Telemetry, heartbeats, acknowledgements and the fence are not impaired: the
recorder is the experiment's instrument, and the fence is a mission, uploaded
with the acknowledged mission protocol (timeouts and retries), not a stream. A vehicle's own broadcast, heard
back on the fleet-wide key, is not a link either.

:class:`NodeLinks` is the receiver's side, the same in both transports: the
messages a node would have used at sim time ``now_s`` go in, and what has
crossed its links by then comes out. A message is offered to its link at its
own sim stamp (the sender's clock when it sent it; ``now_s`` for a command,
which has none), so an in-memory run and a lockstep
Zenoh run, which hand a node the same messages at the same tick, are the same
experiment bit for bit. Each link is seeded from (seed, its name), e.g.
``neighbour:3->2``. During an :class:`Outage` every radio link (neighbour,
leader, command) to or from the vehicle drops what is offered (counted as
``cut``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from comms.link_model import Link, LinkConfig
from comms.messages import (
    ActuatorCommand,
    LeaderSetpoint,
    Message,
    PositionBroadcast,
    UavStateMsg,
    UsvStateMsg,
    VehicleCommand,
)

__all__ = ["STREAM_CLASSES", "RADIO_CLASSES", "LinkPlan", "NodeLinks", "Outage", "link_name", "link_report",
           "merge_reports", "stream_totals"]

STREAM_CLASSES = ("state", "actuator", "neighbour", "leader", "command")
RADIO_CLASSES = ("neighbour", "leader", "command")
_PERFECT = LinkConfig()


@dataclass(frozen=True)
class Outage:
    """Every radio link to and from ``sysid`` is cut during [start_s, end_s)."""

    sysid: int
    start_s: float
    end_s: float

    def covers(self, sysid: int, time_s: float) -> bool:
        return sysid == self.sysid and self.start_s <= time_s < self.end_s


@dataclass(frozen=True)
class LinkPlan:
    """The link configuration of every directed link of a fleet.

    ``classes`` maps a stream class to its :class:`LinkConfig` (missing =
    perfect); ``pairs`` maps (class, sender sysid, receiver sysid) to a config
    that overrides the class's; ``seed`` seeds every link.
    """

    classes: Mapping[str, LinkConfig] = field(default_factory=dict)
    pairs: Mapping[tuple[str, int, int], LinkConfig] = field(default_factory=dict)
    outages: tuple[Outage, ...] = ()
    seed: int = 0

    def __post_init__(self) -> None:
        for name in [*self.classes, *(p[0] for p in self.pairs)]:
            if name not in STREAM_CLASSES:
                raise ValueError(f"stream class {name!r}: one of {', '.join(STREAM_CLASSES)}")

    def config(self, stream: str, sender: int, receiver: int) -> LinkConfig:
        return self.pairs.get((stream, sender, receiver), self.classes.get(stream, _PERFECT))

    @property
    def enabled(self) -> bool:
        """False when every link is perfect and nothing is cut: the run is the run without links."""
        configs = [*self.classes.values(), *self.pairs.values()]
        return bool(self.outages) or any(not c.is_perfect for c in configs)

    def tightest_cap_bps(self, stream: str, sender: int, receivers: Iterable[int]) -> float | None:
        """The lowest bandwidth cap on the sender's ``stream`` links to ``receivers`` (None: no cap)."""
        caps = [b.rate_bps for r in receivers if (b := self.config(stream, sender, r).bandwidth) is not None]
        return min(caps) if caps else None


def link_name(stream: str, sender: int, receiver: int) -> str:
    return f"{stream}:{sender}->{receiver}"


_STATE_TYPES = (UsvStateMsg, UavStateMsg)



class NodeLinks:
    """The inbound links of one receiving node (``receiver`` sysid), created as messages arrive.

    ``size_of(message)`` gives a message's MAVLink 2 frame length in bytes;
    ``physics_sysid`` and ``gcs_sysid`` name the senders of states and of the
    leader and fence.
    """

    def __init__(self, plan: LinkPlan, receiver: int, size_of: Any, physics_sysid: int, gcs_sysid: int) -> None:
        self.plan = plan
        self.receiver = receiver
        self.size_of = size_of
        self.physics_sysid = physics_sysid
        self.gcs_sysid = gcs_sysid
        self.links: dict[tuple[str, int], Link] = {}
        self.cut: dict[tuple[str, int], int] = {}
        self._perfect: set[tuple[str, int]] = set()  # links that change nothing: passed through, not modelled
        self._delayed: set[Link] = set()  # links with frames queued or in flight

    def _route(self, msg: Message) -> tuple[str, int, float | None] | None:
        """(class, sender, stamp) of any message but a broadcast (routed in :meth:`filter`), or None
        when it crosses no impaired link."""
        if isinstance(msg, _STATE_TYPES):
            return "state", self.physics_sysid, msg.time_s
        if isinstance(msg, ActuatorCommand):
            return "actuator", msg.sysid, msg.time_s
        if isinstance(msg, LeaderSetpoint):
            return "leader", self.gcs_sysid, msg.time_s
        if isinstance(msg, VehicleCommand):
            return "command", msg.source_sysid, None
        return None

    def _link(self, stream: str, sender: int) -> Link | None:
        """The link (created on first use), or None for a perfect link no outage touches."""
        key = (stream, sender)
        if key in self._perfect:
            return None
        config = self.plan.config(stream, sender, self.receiver)
        if config.is_perfect and not (stream in RADIO_CLASSES and any(
                o.sysid in (sender, self.receiver) for o in self.plan.outages)):
            self._perfect.add(key)
            return None
        link = Link(config, self.plan.seed, link_name(stream, sender, self.receiver))
        self.links[key] = link
        return link

    def _is_cut(self, stream: str, sender: int, time_s: float) -> bool:
        if stream not in RADIO_CLASSES:
            return False
        return any(o.covers(sender, time_s) or o.covers(self.receiver, time_s) for o in self.plan.outages)

    def filter(self, messages: list[Message], now_s: float) -> list[Message]:
        """What of ``messages`` (and of earlier ones still in flight) has crossed by ``now_s``.

        Unimpaired messages come first, in their order; then the deliveries in
        arrival order (ties broken by link name, then offer order).
        """
        out: list[Message] = []
        arrived: list[tuple[float, str, int, Message]] = []
        links = self.links
        outages = self.plan.outages
        size_of = self.size_of
        receiver = self.receiver
        stamp: float | None
        for msg in messages:
            if isinstance(msg, PositionBroadcast):  # most of the traffic: routed inline
                if msg.sysid == receiver:
                    out.append(msg)
                    continue
                stream, sender, stamp = "neighbour", msg.sysid, msg.time_s
            else:
                route = self._route(msg)
                if route is None:
                    out.append(msg)
                    continue
                stream, sender, stamp = route
            link = links.get((stream, sender)) or self._link(stream, sender)
            if link is None:
                out.append(msg)
                continue
            clock = link.clock_s
            sent_s = now_s if stamp is None else stamp
            if clock is not None and sent_s < clock:
                sent_s = clock  # stamped before the link's clock (late over the network): offered now
            if outages and self._is_cut(stream, sender, sent_s):
                self.cut[(stream, sender)] = self.cut.get((stream, sender), 0) + 1
                link.refuse()
                continue
            if link.direct:  # arrives now or never: no queue, no flight
                if link.pass_through(size_of(msg), sent_s):
                    arrived.append((sent_s, link.name, link.counters.offered, msg))
            else:
                link.offer(size_of(msg), msg, sent_s)
                self._delayed.add(link)
        if self._delayed:
            for link in list(self._delayed):
                name = link.name
                for i, d in enumerate(link.deliver_timed_until(now_s)):
                    arrived.append((d.arrival_s, name, i, d.payload))
                if not link.pending:
                    self._delayed.discard(link)
        if len(arrived) > 1:
            arrived.sort()  # (arrival, link name, offer index) are unique: the messages are never compared
        out.extend(a[3] for a in arrived)
        return out

    def radio_summary(self) -> tuple[int, int]:
        """(frames lost so far on the inbound radio links, loss model, cuts and queue drops together;
        the free share of the fullest bandwidth queue among them, in percent)."""
        lost, free_pct = 0, 100
        for (stream, _), link in self.links.items():
            if stream not in RADIO_CLASSES:
                continue
            lost += link.counters.lost + link.counters.queue_drops
            bucket = link.config.bandwidth
            if bucket is not None and bucket.queue_limit_frames > 0:
                free_pct = min(free_pct, round(100 * (1 - link.queued / bucket.queue_limit_frames)))
        return lost, free_pct

    def report(self) -> dict[str, dict[str, Any]]:
        """One entry per inbound link (see :func:`link_report`)."""
        return {link.name: link_report(link, self.cut.get(key, 0)) for key, link in sorted(
            self.links.items(), key=lambda item: item[1].name)}


def link_report(link: Link, cut: int = 0) -> dict[str, Any]:
    """``sent`` (offered), ``delivered``, ``lost`` (loss model and cuts), ``cut``, ``queue_drops``,
    ``loss_ratio`` = (lost + queue_drops) / sent, ``bps_mean``, ``bps_peak`` over ``window_s``."""
    c = link.counters
    sent = c.offered
    return {
        "sent": sent, "delivered": c.delivered, "lost": c.lost, "cut": cut, "queue_drops": c.queue_drops,
        "queued": link.queued, "in_flight": link.in_flight,
        "loss_ratio": (c.lost + c.queue_drops) / sent if sent else 0.0,
        "bps_mean": link.bps_mean, "bps_peak": link.bps_peak, "window_s": link.config.rate_window_s,
        "bytes_delivered": c.bits_delivered // 8,
    }


def merge_reports(reports: Iterable[Mapping[str, dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """One ``links`` mapping from every receiver's report."""
    merged: dict[str, dict[str, Any]] = {}
    for r in reports:
        merged.update(r)
    return dict(sorted(merged.items()))


def stream_totals(links: Mapping[str, Mapping[str, Any]], sim_time_s: float) -> dict[str, dict[str, Any]]:
    """Per stream class: the sums of its links, the delivered ratio and the mean delivered bytes/s."""
    totals: dict[str, dict[str, Any]] = {}
    for name, entry in links.items():
        stream = name.split(":", 1)[0]
        t = totals.setdefault(stream, {"links": 0, "sent": 0, "delivered": 0, "lost": 0, "cut": 0,
                                       "queue_drops": 0, "bytes_delivered": 0, "bps_peak_max": 0.0})
        t["links"] += 1
        for k in ("sent", "delivered", "lost", "cut", "queue_drops", "bytes_delivered"):
            t[k] += entry[k]
        t["bps_peak_max"] = max(t["bps_peak_max"], entry["bps_peak"])
    for t in totals.values():
        t["delivered_ratio"] = t["delivered"] / t["sent"] if t["sent"] else 1.0
        t["bytes_per_s"] = t["bytes_delivered"] / sim_time_s if sim_time_s > 0 and math.isfinite(sim_time_s) else None
    return totals
