"""Link loss from MAVLink sequence numbers, per (sysid, compid).

A gap in the 8-bit sequence counts its frames as lost. A frame whose sequence
is behind the newest (by less than half the range) is either one of those
counted lost arriving late (``reordered``: it is taken off ``lost``) or one
already received (``duplicates``), told apart by the sequence numbers of the
last half range received. Neither counts as 255 lost frames, which is what a
plain "expected next" counter such as pymavlink's reports.
"""

from __future__ import annotations

from dataclasses import dataclass, field

_HALF = 128


@dataclass
class SourceCounts:
    received: int = 0
    lost: int = 0
    reordered: int = 0
    duplicates: int = 0
    newest: int | None = None
    _newest_ext: int = 0  # the newest sequence number, unwrapped
    _recent: set[int] = field(default_factory=set)  # unwrapped numbers received in the last half range

    @property
    def late(self) -> int:
        """Frames that arrived after a newer one: reordered or repeated."""
        return self.reordered + self.duplicates

    @property
    def loss_ratio(self) -> float:
        total = self.received - self.duplicates + self.lost
        return self.lost / total if total else 0.0


@dataclass
class SequenceTracker:
    sources: dict[tuple[int, int], SourceCounts] = field(default_factory=dict)

    def add(self, sysid: int, compid: int, sequence: int) -> None:
        counts = self.sources.setdefault((sysid, compid), SourceCounts())
        counts.received += 1
        if counts.newest is None:
            counts.newest = sequence
            counts._recent.add(0)
            return
        ahead = (sequence - counts.newest) % 256
        if 0 < ahead < _HALF:
            counts.lost += ahead - 1
            counts._newest_ext += ahead
            counts.newest = sequence
            counts._recent.add(counts._newest_ext)
            horizon = counts._newest_ext - _HALF
            if len(counts._recent) > 2 * _HALF:
                counts._recent = {s for s in counts._recent if s > horizon}
            return
        ext = counts._newest_ext - (counts.newest - sequence) % 256
        if ext in counts._recent:
            counts.duplicates += 1
        else:
            counts.reordered += 1  # counted lost when a newer frame came first
            counts._recent.add(ext)
            if counts.lost:
                counts.lost -= 1
