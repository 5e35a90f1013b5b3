"""Link loss from MAVLink sequence numbers, per (sysid, compid).

A gap in the 8-bit sequence counts its frames as lost; a frame whose sequence
is behind the newest (by less than half the range) is reordered or duplicated
and counted as such, not as 255 lost frames (which is what a plain
"expected next" counter such as pymavlink's reports).
"""

from __future__ import annotations

from dataclasses import dataclass, field

_HALF = 128


@dataclass
class SourceCounts:
    received: int = 0
    lost: int = 0
    late: int = 0
    newest: int | None = None

    @property
    def loss_ratio(self) -> float:
        total = self.received + self.lost
        return self.lost / total if total else 0.0


@dataclass
class SequenceTracker:
    sources: dict[tuple[int, int], SourceCounts] = field(default_factory=dict)

    def add(self, sysid: int, compid: int, sequence: int) -> None:
        counts = self.sources.setdefault((sysid, compid), SourceCounts())
        counts.received += 1
        if counts.newest is None:
            counts.newest = sequence
            return
        ahead = (sequence - counts.newest) % 256
        if ahead == 0 or ahead >= _HALF:
            counts.late += 1  # a duplicate, or a frame that arrived after newer ones
            if counts.lost and ahead >= _HALF:
                counts.lost -= 1  # it had been counted lost when the newer frame arrived
            return
        counts.lost += ahead - 1
        counts.newest = sequence
