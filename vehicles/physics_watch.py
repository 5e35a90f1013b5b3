"""Noticing that the physics has gone: no state for a while of wall time.

Without the physics there is no sim time, so this one failsafe runs on the
wall clock. A vehicle cannot actuate anything without the physics; what it
can do is say so: its HEARTBEAT shows MAV_STATE_CRITICAL and mode HOLD until
states come again.
"""

from __future__ import annotations


class PhysicsWatch:
    """Counts the physics' outages: ``timeout_s`` of wall time without a state, after the first one."""

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self.last_state_wall_s: float | None = None
        self.lost = False
        self.detected_after_s: list[float] = []

    def state_seen(self, now_s: float) -> None:
        self.last_state_wall_s = now_s
        self.lost = False

    def check(self, now_s: float) -> bool:
        """True when, at ``now_s``, the physics has just been found lost (once per outage)."""
        if self.lost or self.last_state_wall_s is None or now_s - self.last_state_wall_s <= self.timeout_s:
            return False
        self.lost = True
        self.detected_after_s.append(now_s - self.last_state_wall_s)
        return True

    def report(self) -> dict:
        return {"physics_outages": len(self.detected_after_s), "physics_lost_detected_after_s": self.detected_after_s}
