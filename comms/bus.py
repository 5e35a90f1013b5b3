"""The bus interface every transport implements, and the in-memory transport.

A node publishes a message on a key and reads what its subscriptions have
collected with :meth:`Subscription.drain`. Delivery in memory is immediate and
ordered; a node sees what was published before it drains.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Collection
from typing import Protocol

from comms.keys import key_matches
from comms.messages import Message


class Subscription(Protocol):
    def drain(self) -> list[Message]:
        """Every message received since the last drain, oldest first."""
        ...


class Bus(Protocol):
    def publish(self, key: str, message: Message) -> None: ...

    def subscribe(self, key_expr: str) -> Subscription: ...


class MemorySubscription:
    def __init__(self, key_expr: str, owner: int | None = None) -> None:
        self.key_expr = key_expr
        self.owner = owner
        self._queue: deque[Message] = deque()

    def push(self, message: Message) -> None:
        self._queue.append(message)

    def drain(self) -> list[Message]:
        items = list(self._queue)
        self._queue.clear()
        return items


Audience = Callable[[str, Message], Collection[int] | None]


class _Route:
    """The subscriptions of one key: all of them in order, those of no owner, and those of each owner."""

    __slots__ = ("every", "unowned", "owned")

    def __init__(self, subs: list[MemorySubscription]) -> None:
        self.every = subs
        self.unowned = [s for s in subs if s.owner is None]
        self.owned: dict[int, list[MemorySubscription]] = {}
        for s in subs:
            if s.owner is not None:
                self.owned.setdefault(s.owner, []).append(s)


class MemoryBus:
    """Single-process bus: deterministic, with the routes of each key cached.

    ``carry``, when given, turns each published message into what subscribers
    receive: the MAVLink codec's ``round_trip`` makes the in-memory bus carry
    exactly what the wire carries (float32 fields, rounded stamps).

    ``audience``, when given, names the owners (sysids) that receive a carried
    message, or None for every subscriber; a subscription of no owner always
    receives (fleet.neighbourhood narrows the position reports).
    """

    def __init__(self, carry: Callable[[Message], Message] | None = None, audience: Audience | None = None) -> None:
        self._by_expr: dict[str, list[MemorySubscription]] = {}
        self._routes: dict[str, _Route] = {}
        self._carry = carry
        self._audience = audience
        self.published = 0

    def subscribe(self, key_expr: str, owner: int | None = None) -> MemorySubscription:
        sub = MemorySubscription(key_expr, owner)
        self._by_expr.setdefault(key_expr, []).append(sub)
        self._routes.clear()
        return sub

    def _matching(self, key: str) -> list[MemorySubscription]:
        """The subscriptions whose key expression matches ``key``: a plain expression by lookup, only those
        with a wildcard by matching (a fleet's N vehicles share a few)."""
        subs = list(self._by_expr.get(key, ()))
        for expr, group in self._by_expr.items():
            if "*" in expr and key_matches(expr, key):
                subs += group
        return subs

    def publish(self, key: str, message: Message) -> None:
        route = self._routes.get(key)
        if route is None:
            route = _Route(self._matching(key))
            self._routes[key] = route
        self.published += 1
        if self._carry is not None:
            message = self._carry(message)
        owners = None if self._audience is None else self._audience(key, message)
        if owners is None:
            for sub in route.every:
                sub.push(message)
            return
        for sub in route.unowned:
            sub.push(message)
        owned = route.owned
        for owner in owners:
            for sub in owned.get(owner, ()):
                sub.push(message)
