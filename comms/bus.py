"""The bus interface every transport implements, and the in-memory transport.

A node publishes a message on a key and reads what its subscriptions have
collected with :meth:`Subscription.drain`. Delivery in memory is immediate and
ordered; a node sees what was published before it drains.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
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
    def __init__(self, key_expr: str) -> None:
        self.key_expr = key_expr
        self._queue: deque[Message] = deque()

    def push(self, message: Message) -> None:
        self._queue.append(message)

    def drain(self) -> list[Message]:
        items = list(self._queue)
        self._queue.clear()
        return items


class MemoryBus:
    """Single-process bus: deterministic, with the routes of each key cached.

    ``carry``, when given, turns each published message into what subscribers
    receive: the MAVLink codec's ``round_trip`` makes the in-memory bus carry
    exactly what the wire carries (float32 fields, rounded stamps).
    """

    def __init__(self, carry: Callable[[Message], Message] | None = None) -> None:
        self._subscriptions: list[MemorySubscription] = []
        self._routes: dict[str, list[MemorySubscription]] = {}
        self._carry = carry
        self.published = 0

    def subscribe(self, key_expr: str) -> MemorySubscription:
        sub = MemorySubscription(key_expr)
        self._subscriptions.append(sub)
        self._routes.clear()
        return sub

    def publish(self, key: str, message: Message) -> None:
        route = self._routes.get(key)
        if route is None:
            route = [s for s in self._subscriptions if key_matches(s.key_expr, key)]
            self._routes[key] = route
        self.published += 1
        if self._carry is not None:
            message = self._carry(message)
        for sub in route:
            sub.push(message)
