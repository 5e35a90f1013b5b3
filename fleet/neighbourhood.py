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
from array import array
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
    :meth:`begin_tick` before the vehicles step.

    The positions and the held reports are kept in flat typed arrays, one slot per vehicle and one per
    (receiver, sender) pair, so that :meth:`begin_tick` checks them all with numpy at once, and builds the
    audiences again only when who is near whom has changed. Only an avoider outside the
    sender's graph listeners holds a report here: a listener hears every report anyway."""

    def __init__(self, nodes: Sequence[VehicleNode], margin_m: float) -> None:
        self._nodes = list(nodes)
        self.margin_m = margin_m
        ids = [n.sysid for n in self._nodes]
        self._ids = ids
        self._row = {s: k for k, s in enumerate(ids)}
        self._listeners = {j: frozenset(n.sysid for n in self._nodes if j in n.guidance.neighbour_ids) for j in ids}
        self._avoiders = {j: frozenset(n.sysid for n in self._nodes
                                       if n.guidance.role.avoids_collisions and j in n.guidance.role.peers_to_avoid)
                          for j in ids}
        self._full = {j: self._listeners[j] | self._avoiders[j] for j in ids}
        self._full_holders = {j: self._avoiders[j] - self._listeners[j] for j in ids}
        self._x_m = array("d", [math.nan] * len(ids))  # each vehicle's latest report, or its seeded position, or NaN
        self._y_m = array("d", [math.nan] * len(ids))
        self._reported: set[int] = set()
        self._audience = self._full  # until the first begin_tick
        self._holders = self._full_holders  # sender: who keeps its reports in the pairs below
        self._pair_of: dict[int, dict[int, int]] = {}  # sender: receiver: pair slot
        self._pair_receiver_row = array("q")
        self._pair_sender_row = array("q")
        self._pair_x_m = array("d")  # the last report the receiver got from the sender
        self._pair_y_m = array("d")
        self._pair_speed_m_s = array("d")
        self._near_keys: np.ndarray | None = None  # who was near whom at the last begin_tick, as heard below
        self._seed_slack_m = 0.0

    def seed(self, states: Iterable[Message], slack_m: float) -> None:
        """Before the first reports: the vehicles' first states, each within ``slack_m`` of the point it
        will report (the USV's hand point is ahead of its hull centre)."""
        for msg in states:
            if isinstance(msg, UsvStateMsg):
                self._place(msg.sysid, msg.x_m, msg.y_m)
            elif isinstance(msg, UavStateMsg):
                self._place(msg.sysid, msg.position_m[0], msg.position_m[1])
        self._seed_slack_m = slack_m

    def _place(self, sysid: int, x_m: float, y_m: float) -> None:
        row = self._row.get(sysid)
        if row is not None and sysid not in self._reported:
            self._x_m[row], self._y_m[row] = x_m, y_m

    def begin_tick(self) -> None:
        """Work out this tick's audiences from the latest reports of every vehicle."""
        upper_m = max(n.guidance.radii.collision_upper_m for n in self._nodes)
        timeout_s = max(n.guidance.gains.neighbour_timeout_s for n in self._nodes)
        x_m, y_m = np.array(self._x_m, dtype=float), np.array(self._y_m, dtype=float)
        if np.isnan(x_m).any():
            self._audience = self._full  # someone has neither reported nor been seeded: everyone hears everyone
            self._holders = self._full_holders
            self._near_keys = None
            return
        slack_m = 0.0 if len(self._reported) == len(self._ids) else 2.0 * self._seed_slack_m
        from scipy.spatial import cKDTree  # imported here: a small fleet never needs it

        rows = len(self._ids)
        pairs = cKDTree(np.column_stack((x_m, y_m))).query_pairs(upper_m + self.margin_m + slack_m,
                                                                output_type="ndarray")
        heard = [pairs[:, 0] * rows + pairs[:, 1], pairs[:, 1] * rows + pairs[:, 0]]  # sender row * rows + receiver row
        if self._pair_sender_row:  # ghosts: a held report the receiver could now come within reach of
            receiver_rows = np.array(self._pair_receiver_row)
            reach_m = upper_m + np.array(self._pair_speed_m_s) * timeout_s + self.margin_m
            apart_m = np.hypot(x_m[receiver_rows] - np.array(self._pair_x_m),
                               y_m[receiver_rows] - np.array(self._pair_y_m))
            ghosts = np.flatnonzero(apart_m < reach_m)
            heard.append(np.array(self._pair_sender_row)[ghosts] * rows + receiver_rows[ghosts])
        near_keys = np.sort(np.concatenate(heard))  # a pair may come twice (near, and a ghost): a set below
        if self._near_keys is not None and np.array_equal(near_keys, self._near_keys):
            return  # the same vehicles near each other as last tick: the same audiences
        self._near_keys = near_keys
        ids = self._ids
        near: dict[int, set[int]] = {}  # only the vehicles with someone near: the others hear their listeners
        for key in near_keys.tolist():
            sender_row, receiver_row = divmod(key, rows)
            near.setdefault(ids[sender_row], set()).add(ids[receiver_row])
        self._audience = dict(self._listeners)
        self._holders = {}
        for j, peers in near.items():
            heard_by = self._avoiders[j] & peers
            self._audience[j] = self._listeners[j] | heard_by
            self._holders[j] = heard_by - self._listeners[j]

    def audience(self, key: str, message: Message) -> Collection[int] | None:
        """The sysids that receive ``message``: None (everyone) unless it is a position report."""
        if not isinstance(message, PositionBroadcast):
            return None
        j = message.sysid
        row = self._row.get(j)
        if row is None:
            return None  # not one of the fleet: whoever subscribed hears it
        self._reported.add(j)
        self._x_m[row], self._y_m[row] = message.x_m, message.y_m
        owners = self._audience.get(j, self._full[j])
        holders = self._holders.get(j, _NOBODY)
        if holders:
            self._hold(j, holders, message.x_m, message.y_m, math.hypot(message.vx_m_s, message.vy_m_s))
        return owners

    def _hold(self, sender: int, receivers: frozenset[int], x_m: float, y_m: float, speed_m_s: float) -> None:
        """The report each of ``receivers`` now holds of ``sender``."""
        slots = self._pair_of.get(sender)
        if slots is None:
            slots = self._pair_of[sender] = {}
        for i in receivers:
            p = slots.get(i)
            if p is None:
                slots[i] = len(self._pair_sender_row)
                self._pair_receiver_row.append(self._row[i])
                self._pair_sender_row.append(self._row[sender])
                self._pair_x_m.append(x_m)
                self._pair_y_m.append(y_m)
                self._pair_speed_m_s.append(speed_m_s)
            else:
                self._pair_x_m[p] = x_m
                self._pair_y_m[p] = y_m
                self._pair_speed_m_s[p] = speed_m_s


_NOBODY: frozenset[int] = frozenset()
