"""What a vehicle may see at a tick, so that a distributed lockstep run computes
exactly what the in-memory run does.

In memory, at tick k a vehicle sees its state of t_k, every broadcast of
ticks before k, the leader setpoint of t_k when one is due, and the fence. Over
a network those arrive in any order: :class:`LockstepInbox` holds back what is
too new (a neighbour's broadcast of tick k itself) and says when a tick's
inputs are all there. A deadline bounds the wait; what is missing then is
simply not there, as on a lossy link, and its sender is not waited for again
until it is heard (comms.presence: a dead neighbour or GCS must not cost the
deadline every tick).
"""

from __future__ import annotations

from comms.messages import LeaderSetpoint, Message, ObstacleSet, PositionBroadcast
from comms.presence import Presence
from comms.schedule import is_due, tick_of

LEADER = "leader"  # the peer that sends leader setpoints, for Presence
FENCE = "fence"  # the peer that announces the fence at tick 0 (a vehicle also holds its stored fence)


class LockstepInbox:
    def __init__(self, own_sysid: int, state_type: type, broadcasters: set[int], pinned: bool,
                 control_period_s: float, broadcast_every: int, leader_every: int) -> None:
        self.own_sysid = own_sysid
        self.state_type = state_type
        self.broadcasters = broadcasters - {own_sysid}
        self.pinned = pinned
        self.period_s = control_period_s
        self.broadcast_every = broadcast_every
        self.leader_every = leader_every
        self.held: list[Message] = []
        self.newest_broadcast_tick: dict[int, int] = {}
        self.newest_leader_tick = -1
        self.have_fence = False
        self.presence = Presence()

    def add(self, messages: list[Message]) -> None:
        for m in messages:
            if isinstance(m, PositionBroadcast):
                if m.sysid == self.own_sysid:
                    continue
                k = tick_of(m.time_s, self.period_s)
                if k > self.newest_broadcast_tick.get(m.sysid, -1):
                    self.newest_broadcast_tick[m.sysid] = k
                self.presence.heard(m.sysid)
            elif isinstance(m, LeaderSetpoint):
                self.newest_leader_tick = max(self.newest_leader_tick, tick_of(m.time_s, self.period_s))
                self.presence.heard(LEADER)
            elif isinstance(m, ObstacleSet):
                self.have_fence = True
                self.presence.heard(FENCE)
            self.held.append(m)

    def next_state_time(self, newest: bool = False) -> float | None:
        """The oldest held state's time (lockstep: every tick in turn), or the newest (real time:
        a vehicle that fell behind skips to the present, and the skipped states are counted)."""
        times = [m.time_s for m in self.held if isinstance(m, self.state_type)]
        if not times:
            return None
        return max(times) if newest else min(times)

    def missing(self, time_s: float) -> list[str]:
        """What tick ``time_s`` still lacks (empty when it can be computed), from the peers still waited for."""
        return [what for what, _ in self._lacking(time_s)]

    def give_up(self, time_s: float) -> None:
        """The deadline of tick ``time_s`` has passed: stop waiting for the peers it still lacks."""
        self.presence.gave_up_on(peer for _, peer in self._lacking(time_s))

    def _lacking(self, time_s: float) -> list[tuple[str, object]]:
        k = tick_of(time_s, self.period_s)
        wait = self.presence.waits_for
        lacking: list[tuple[str, object]] = []
        if not self.have_fence and wait(FENCE):
            lacking.append(("fence", FENCE))
        if self.pinned and is_due(k, self.leader_every) and self.newest_leader_tick < k and wait(LEADER):
            lacking.append(("leader", LEADER))
        if k >= 1 and is_due(k - 1, self.broadcast_every):
            lacking += [(f"position of {s}", s) for s in sorted(self.broadcasters)
                        if self.newest_broadcast_tick.get(s, -1) < k - 1 and wait(s)]
        return lacking

    def take(self, time_s: float) -> list[Message]:
        """The messages of tick ``time_s``, in arrival order; newer broadcasts stay held."""
        k = tick_of(time_s, self.period_s)
        out, keep = [], []
        for m in self.held:
            if isinstance(m, self.state_type):
                mk = tick_of(m.time_s, self.period_s)
                (out if mk == k else keep if mk > k else []).append(m)
            elif isinstance(m, PositionBroadcast):
                (out if tick_of(m.time_s, self.period_s) < k else keep).append(m)
            elif isinstance(m, LeaderSetpoint):
                (out if tick_of(m.time_s, self.period_s) <= k else keep).append(m)
            else:
                out.append(m)
        self.held = keep
        return out
