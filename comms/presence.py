"""Whom a lockstep process still waits for.

Lockstep waits at each tick for what every peer sends at it, up to a
deadline. A peer whose process has died would cost that deadline at every
tick, so a peer that lets a deadline pass is presumed gone: it is waited for
no longer until something from it is heard again. A peer that was only slow
costs at most one more tick without its input; a run with no deadline miss is
unchanged.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Hashable, Iterable


class Presence:
    """The peers waited for, and how often each was given up on (``absences``)."""

    def __init__(self) -> None:
        self.absent: set[Hashable] = set()
        self.absences: Counter = Counter()

    def waits_for(self, peer: Hashable) -> bool:
        return peer not in self.absent

    def heard(self, peer: Hashable) -> None:
        self.absent.discard(peer)

    def gave_up_on(self, peers: Iterable[Hashable]) -> None:
        """The deadline passed without these peers: wait for them no longer until they are heard."""
        for peer in peers:
            if peer not in self.absent:
                self.absent.add(peer)
                self.absences[peer] += 1

    def report(self) -> dict[str, int]:
        """Per peer (as text, for JSON): how often a deadline passed without it and it was then not waited for."""
        return {str(peer): n for peer, n in sorted(self.absences.items(), key=lambda kv: str(kv[0]))}
