"""Who needs a position report, for the in-memory bus (issue 13): not every vehicle.

A vehicle uses another's report in two places only: the consensus, over its
graph neighbours, and the collision field, over its ``peers_to_avoid``, where a
peer farther than R_hi adds exactly zero. Every other report it files changes
nothing it sends (``any_stale`` only gates a failsafe that also needs a lost
graph neighbour). So a report goes to the sender's graph listeners always, and
to an avoiding peer only when it can matter there:

- the two were within R_hi + ``margin_m`` at their last reports, or
- the peer still holds an older report of the sender (a *ghost*: it keeps a
  silent vessel in its field) that it could bring within R_hi + margin_m,
  extrapolated by its speed for up to ``neighbour_timeout_s``: then it gets
  the new report, as it would have with full delivery.

``margin_m`` covers what both can move, at ``speed_max_m_s``, between the
reports compared and the step that uses the report; within that bound the
run is the full-delivery run bit for bit. Pairs are found with a k-d tree
(scipy's cKDTree), so a tick costs N log N, not N^2. A fleet of fewer than
``NARROW_FROM_VEHICLES`` is not narrowed: there the bookkeeping costs more than
the reports it saves (Case 1, 5 vehicles: 1.2x slower whole-process narrowed).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Iterable, Sequence

import numpy as np

from comms.messages import Message, PositionBroadcast, UavStateMsg, UsvStateMsg
from vehicles.node import VehicleNode


NARROW_FROM_VEHICLES = 16


def reach_margin_m(speed_max_m_s: float, control_period_s: float, broadcast_every_ticks: int) -> float:
    """The margin_m of the module docstring: both vessels at ``speed_max_m_s`` on each axis, over the
    reports' age (up to ``broadcast_every_ticks``) and the ticks until the report is used, twice over."""
    ticks = 2 * broadcast_every_ticks + 2
    return 2.0 * math.sqrt(2.0) * speed_max_m_s * ticks * control_period_s


class Neighbourhood:
    """The audience of each position report (:class:`comms.bus.MemoryBus`'s ``audience``); call
    :meth:`begin_tick` before the vehicles step."""

    def __init__(self, nodes: Sequence[VehicleNode], margin_m: float) -> None:
        self._nodes = list(nodes)
        self.margin_m = margin_m
        ids = [n.sysid for n in self._nodes]
        self._listeners = {j: frozenset(n.sysid for n in self._nodes if j in n.guidance.neighbour_ids) for j in ids}
        self._avoiders = {j: frozenset(n.sysid for n in self._nodes
                                       if n.guidance.role.avoids_collisions and j in n.guidance.role.peers_to_avoid)
                          for j in ids}
        self._full = {j: self._listeners[j] | self._avoiders[j] for j in ids}
        self._latest: dict[int, tuple[float, float]] = {}
        self._held: dict[tuple[int, int], tuple[float, float, float]] = {}  # (receiver, sender): x, y, speed
        self._audience: dict[int, frozenset[int]] = {}
        self._seeded: dict[int, tuple[float, float]] = {}
        self._seed_slack_m = 0.0

    def seed(self, states: Iterable[Message], slack_m: float) -> None:
        """Before the first reports: the vehicles' first states, each within ``slack_m`` of the point it
        will report (the USV's hand point is ahead of its hull centre)."""
        for msg in states:
            if isinstance(msg, UsvStateMsg):
                self._seeded[msg.sysid] = (msg.x_m, msg.y_m)
            elif isinstance(msg, UavStateMsg):
                self._seeded[msg.sysid] = (msg.position_m[0], msg.position_m[1])
        self._seed_slack_m = slack_m

    def begin_tick(self) -> None:
        """Work out this tick's audiences from the latest reports of every vehicle."""
        upper_m = max(n.guidance.radii.collision_upper_m for n in self._nodes)
        timeout_s = max(n.guidance.gains.neighbour_timeout_s for n in self._nodes)
        known = {**self._seeded, **self._latest}
        if len(known) < len(self._nodes):
            self._audience = self._full  # someone has neither reported nor been seeded: everyone hears everyone
            return
        slack_m = 0.0 if len(self._latest) == len(self._nodes) else 2.0 * self._seed_slack_m
        from scipy.spatial import cKDTree  # imported here: a small fleet never needs it

        ids = list(known)
        points = np.array([known[s] for s in ids], dtype=float)
        near: dict[int, set[int]] = {s: set() for s in ids}
        for a, b in cKDTree(points).query_pairs(upper_m + self.margin_m + slack_m):
            near[ids[a]].add(ids[b])
            near[ids[b]].add(ids[a])
        for (i, j), (x, y, speed) in self._held.items():
            xi, yi = self._latest[i]
            if math.hypot(xi - x, yi - y) < upper_m + speed * timeout_s + self.margin_m:
                near[j].add(i)
        self._audience = {j: self._listeners[j] | (self._avoiders[j] & near[j]) for j in ids}

    def audience(self, key: str, message: Message) -> Collection[int] | None:
        """The sysids that receive ``message``: None (everyone) unless it is a position report."""
        if not isinstance(message, PositionBroadcast):
            return None
        j = message.sysid
        self._latest[j] = (message.x_m, message.y_m)
        owners = self._audience.get(j, self._full.get(j))
        if owners is None:
            return None
        speed = math.hypot(message.vx_m_s, message.vy_m_s)
        held = self._held
        for i in owners & self._avoiders[j]:
            held[(i, j)] = (message.x_m, message.y_m, speed)
        return owners
