"""The bus interface of :mod:`comms.bus` over an Eclipse Zenoh session.

:class:`ZenohBus` implements what :class:`comms.bus.MemoryBus` does, between
processes: ``publish(key, message)`` and ``subscribe(key_expr)``, whose
subscription's ``drain()`` returns every message received since the last
drain, oldest first. It knows nothing of the wire format: the caller injects
``encode(message) -> bytes`` and ``decode(bytes, key) -> message`` (the MAVLink
2 codec in the fleet, anything in tests; the key tells it, for instance, which
vehicle a state frame describes). ``decode`` signals a payload it cannot read
by raising :class:`ValueError`; the payload is then dropped and counted. A
decoder that also refuses payloads it can read (implausible values, the wrong
sender) names the ValueError subclasses it raises for those in ``rejected``,
and they are counted apart.

Threading: zenoh runs subscription callbacks on its own threads. A callback
decodes the payload and appends the message to the subscription's queue under
a :class:`threading.Condition`, which it notifies once a waiter's predicate
holds, so a lockstep process can block in :meth:`ZenohSubscription.wait`
until, say, every command of tick k has arrived, without polling and without
waking at each one. ``publish`` may be called from any thread.
zenoh-python hands each sample to a Python thread of its subscription (its
default): decoding on zenoh's own receiving thread (``indirect=False``, marked
unstable) measured 5-8 % faster per lockstep tick within the noise, and would
hold that thread, and the session's reading of its link, for as long as a
loaded machine keeps the GIL from it.

Delivery is what zenoh gives: reliable and in order per publisher and key
(zenoh's default reliability, RELIABLE, and congestion control BLOCK so
a full queue slows the sender rather than dropping a command), and nothing is
stored: a message published before the subscriber's declaration has reached
the publisher's session is not delivered. :meth:`ZenohBus.wait_for_subscribers`
waits for that declaration.

Counters, per concrete key, on both sides (``ZenohBus.counters()``):
``messages_sent`` / ``bytes_sent`` for every ``publish``;
``messages_received`` / ``bytes_received`` for every payload a subscription
of this bus received, readable or not (a payload matching two subscriptions
counts twice); ``decode_errors`` for those dropped because ``decode`` failed,
``rejected`` for those dropped because it raised one of the bus's ``rejected``
exception types, ``signature_rejected`` for those dropped because ``decode``
raised :class:`comms.signing.SignatureRejected` (the signing policy refused
them). So ``messages_received - decode_errors - rejected - signature_rejected``
is what the drains return.

Lifecycle: zenoh-python serves each Python callback from a non-daemon thread
that ends only when its subscriber (or matching listener) is undeclared or the
session closed, so a process that leaves them declared never exits (the
interpreter joins those threads before ``atexit`` runs; zenoh-python issue
#434). Call :meth:`ZenohBus.close` (or use the bus as a context manager) and
then close the session. As a safety net every bus still open is closed by
CPython's pre-join shutdown hook (``threading._register_atexit``) when the
interpreter has it.
"""

from __future__ import annotations

import logging
import threading
import time
import weakref
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any, Generic, TypeVar

import zenoh
import zenoh.handlers

from comms.signing import SignatureRejected

__all__ = ["ZenohBus", "ZenohSubscription", "COUNTER_NAMES"]

M = TypeVar("M")

log = logging.getLogger(__name__)

COUNTER_NAMES = ("messages_sent", "bytes_sent", "messages_received", "bytes_received", "decode_errors", "rejected",
                 "signature_rejected")
_SENT, _BYTES_SENT, _RECEIVED, _BYTES_RECEIVED, _DECODE_ERRORS, _REJECTED, _SIGNATURE_REJECTED = range(
    len(COUNTER_NAMES))


_live_buses: weakref.WeakSet[ZenohBus[Any]] = weakref.WeakSet()
_shutdown_hook_registered = False


def _close_live_buses() -> None:
    for bus in list(_live_buses):
        try:
            bus.close()
        except Exception:  # at shutdown, nothing is worth a traceback here
            pass


def _track(bus: ZenohBus[Any]) -> None:
    """Close ``bus`` at interpreter shutdown before the thread join, if still open."""
    global _shutdown_hook_registered
    _live_buses.add(bus)
    if not _shutdown_hook_registered:
        register = getattr(threading, "_register_atexit", None)  # CPython 3.9+, private
        if register is not None:
            try:
                register(_close_live_buses)
                _shutdown_hook_registered = True
            except RuntimeError:  # already shutting down
                pass


def _reason(exc: BaseException) -> str:
    """A zenoh error without the Rust source location it ends with."""
    text = " ".join(str(exc).split())
    cut = text.find(" at /")
    return (text[:cut] if cut > 0 else text).rstrip(".") or type(exc).__name__


class ZenohSubscription(Generic[M]):
    """What one ``subscribe`` collects; filled by zenoh's callback thread."""

    def __init__(self, bus: ZenohBus, key_expr: str, decode: Callable[[bytes, str], M]) -> None:
        self.key_expr = key_expr
        self._bus = bus
        self._decode = decode
        self._cond = threading.Condition(threading.Lock())
        self._queue: deque[M] = deque()
        self._waiting: list[Callable[[Sequence[M]], bool]] = []  # the predicates of the threads in wait()
        self._closed = False
        self._subscriber: Any = None  # zenoh.Subscriber, set by ZenohBus.subscribe

    # -- the reading side (the node's thread) --------------------------------

    def drain(self) -> list[M]:
        """Every message received since the last drain, oldest first."""
        with self._cond:
            items = list(self._queue)
            self._queue.clear()
        return items

    def pending(self) -> int:
        """How many messages the next drain would return (if nothing else arrives)."""
        with self._cond:
            return len(self._queue)

    def wait(self, predicate: Callable[[Sequence[M]], bool], timeout_s: float) -> bool:
        """Block until ``predicate(pending)`` holds or ``timeout_s`` has passed.

        ``pending`` is the sequence of messages the next drain would return,
        oldest first; the predicate is called at once and again after each
        arrival, with the subscription's lock held, on zenoh's callback
        thread, which wakes the waiting thread only once it holds (a waiter
        for a batch of frames is not woken by each one); so it must be quick,
        must not keep or modify the sequence and must not call back into this
        subscription. Nothing is consumed: drain afterwards. Returns True as
        soon as the predicate holds, False at the timeout or when the
        subscription is closed while the predicate is still false.
        """
        deadline = time.monotonic() + max(0.0, timeout_s)
        with self._cond:
            if predicate(self._queue):
                return True
            self._waiting.append(predicate)
            try:
                while True:
                    remaining = deadline - time.monotonic()
                    if self._closed or remaining <= 0.0:
                        return False
                    self._cond.wait(remaining)
                    if predicate(self._queue):
                        return True
            finally:
                self._waiting.remove(predicate)

    def wait_for_count(self, count: int, timeout_s: float) -> bool:
        """:meth:`wait` until at least ``count`` messages are pending."""
        return self.wait(lambda pending: len(pending) >= count, timeout_s)

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Undeclare the zenoh subscriber; what is pending can still be drained."""
        with self._cond:
            if self._closed:
                return
            self._closed = True
            subscriber, self._subscriber = self._subscriber, None
            self._cond.notify_all()
        # Not under the lock: undeclaring waits for a callback in flight.
        if subscriber is not None:
            try:
                subscriber.undeclare()
            except zenoh.ZError:  # already undeclared, or the session was closed
                pass

    # -- zenoh's callback thread ---------------------------------------------

    def _on_sample(self, sample: zenoh.Sample) -> None:
        try:
            if sample.kind != zenoh.SampleKind.PUT:
                return
            raw = sample.payload.to_bytes()
            key = str(sample.key_expr)
            try:
                message = self._decode(raw, key)
            except SignatureRejected as exc:
                self._bus._count_received(key, len(raw), decoded=False, signature=True)
                log.debug("%s: refused a payload of %d bytes: %s", key, len(raw), exc)
                return
            except ValueError as exc:
                refused = isinstance(exc, self._bus.rejected)
                self._bus._count_received(key, len(raw), decoded=False, refused=refused)
                log.debug("%s: dropped %s payload of %d bytes: %s", key, "a refused" if refused else "an unreadable",
                          len(raw), exc)
                return
            except Exception:
                self._bus._count_received(key, len(raw), decoded=False)
                log.exception("%s: decode raised something other than ValueError; payload dropped", key)
                return
            self._bus._count_received(key, len(raw), decoded=True)
            with self._cond:
                if self._closed:
                    return
                self._queue.append(message)
                if self._waiting and self._completes_a_wait():
                    self._cond.notify_all()
        except Exception:  # never let an exception escape into zenoh's thread
            log.exception("subscription %s: error in the receive callback", self.key_expr)

    def _completes_a_wait(self) -> bool:
        """Whether a waiting thread's predicate holds now (called with the lock held); one that raises counts
        as holding, so its thread evaluates it again and gets the error itself."""
        for predicate in self._waiting:
            try:
                if predicate(self._queue):
                    return True
            except Exception:
                return True
        return False

    def _on_drop(self) -> None:
        """Zenoh dropped the callback (undeclared, or the session closed): wake every waiter."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()


class _Matching:
    """Matching status of one publisher, with a condition its listener notifies."""

    def __init__(self, publisher: zenoh.Publisher) -> None:
        self.publisher = publisher
        self.cond = threading.Condition(threading.Lock())
        self.listener = publisher.declare_matching_listener(self._changed)

    def _changed(self, _status: Any) -> None:
        with self.cond:
            self.cond.notify_all()

    def matching(self) -> bool:
        return bool(self.publisher.matching_status.matching)


class ZenohBus(Generic[M]):
    """The :class:`comms.bus.Bus` interface over a zenoh session.

    The session belongs to the caller (open it with
    :func:`comms.network.open_session`, close it after :meth:`close`).
    ``encode`` turns a message into bytes; ``decode`` turns bytes and their key back into a
    message and raises ValueError on a payload it cannot read; ``rejected`` are
    the ValueError subclasses it raises for a payload it refuses (counted as
    ``rejected`` rather than ``decode_errors``). One publisher is declared per
    key, on its first publish, and kept until :meth:`close`.
    """

    def __init__(
        self,
        session: zenoh.Session,
        encode: Callable[[M], bytes],
        decode: Callable[[bytes, str], M],
        *,
        congestion_control: zenoh.CongestionControl = zenoh.CongestionControl.BLOCK,
        express: bool = False,
        priority: zenoh.Priority | None = None,
        rejected: tuple[type[ValueError], ...] = (),
    ) -> None:
        self._session = session
        self.rejected = tuple(rejected)
        self._encode = encode
        self._decode = decode
        self._publisher_options: dict[str, Any] = {
            "congestion_control": congestion_control,
            "express": express,
        }  # reliability is left at zenoh's default, RELIABLE (the option is unstable API)
        if priority is not None:
            self._publisher_options["priority"] = priority
        self._lock = threading.Lock()  # guards the tables and counters below
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._matching: dict[str, _Matching] = {}
        self._subscriptions: list[ZenohSubscription[M]] = []
        self._counters: dict[str, list[int]] = {}
        self._closed = False
        _track(self)

    # -- the Bus interface ----------------------------------------------------

    def publish(self, key: str, message: M) -> None:
        """Encode ``message`` and put it on ``key`` (a concrete key, no wildcard)."""
        publisher = self._publishers.get(key)
        if publisher is None:
            publisher = self._declare_publisher(key)
        payload = self._encode(message)
        try:
            publisher.put(payload)
        except zenoh.ZError as exc:
            if self._closed:
                raise RuntimeError(f"publish on {key}: the bus is closed") from None
            raise RuntimeError(f"publish on {key}: {_reason(exc)}") from None
        size = len(payload)
        with self._lock:
            c = self._counters.get(key)
            if c is None:
                c = self._counters[key] = [0] * len(COUNTER_NAMES)
            c[_SENT] += 1
            c[_BYTES_SENT] += size

    def subscribe(self, key_expr: str, *, remote_only: bool = False) -> ZenohSubscription[M]:
        """A subscription collecting every message on keys matching ``key_expr``; with ``remote_only``, not
        those this bus's own session publishes (a vehicle need not decode its own broadcasts)."""
        self._check_open()
        sub = ZenohSubscription(self, key_expr, self._decode)
        handler = zenoh.handlers.Callback(sub._on_sample, sub._on_drop)
        origin = zenoh.Locality.REMOTE if remote_only else zenoh.Locality.ANY
        try:
            sub._subscriber = self._session.declare_subscriber(key_expr, handler, allowed_origin=origin)
        except zenoh.ZError as exc:
            raise ValueError(f"cannot subscribe to {key_expr!r}: {_reason(exc)}") from None
        with self._lock:
            self._subscriptions.append(sub)
        return sub

    # -- beyond MemoryBus -----------------------------------------------------

    def wait_for_subscribers(self, key: str, timeout_s: float, *, present: bool = True) -> bool:
        """Block until some subscriber matching ``key`` is known to this session (or,
        with ``present=False``, until none is); True if so within ``timeout_s``.

        Zenoh keeps no history, so a process publishes its first message only
        after this returns True. A subscription of this same session counts.
        """
        publisher = self._publishers.get(key) or self._declare_publisher(key)
        with self._lock:
            state = self._matching.get(key)
            if state is None:
                state = self._matching[key] = _Matching(publisher)
        with state.cond:
            return state.cond.wait_for(lambda: state.matching() == present, max(0.0, timeout_s))

    def counters(self) -> dict[str, dict[str, int]]:
        """Snapshot ``{key: {counter name: value}}`` of every key sent or received."""
        with self._lock:
            return {key: dict(zip(COUNTER_NAMES, c)) for key, c in self._counters.items()}

    def totals(self) -> dict[str, int]:
        """Each counter summed over every key."""
        with self._lock:
            return {name: sum(c[i] for c in self._counters.values()) for i, name in enumerate(COUNTER_NAMES)}

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Undeclare every subscriber, matching listener and publisher (idempotent).

        The session stays open: it belongs to the caller.
        """
        with self._lock:
            if self._closed:
                return
            self._closed = True
            subscriptions, self._subscriptions = self._subscriptions, []
            matching, self._matching = list(self._matching.values()), {}
            publishers, self._publishers = list(self._publishers.values()), {}
        for sub in subscriptions:
            sub.close()
        for entity in [m.listener for m in matching] + publishers:
            try:
                entity.undeclare()
            except zenoh.ZError:  # already gone with a closed session
                pass
        _live_buses.discard(self)

    def __enter__(self) -> ZenohBus[M]:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # -- internals ------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the bus is closed")

    def _declare_publisher(self, key: str) -> zenoh.Publisher:
        if "*" in key or "$" in key:
            raise ValueError(f"cannot publish on {key!r}: a message goes to a concrete key, not a key expression")
        with self._lock:
            self._check_open()
            publisher = self._publishers.get(key)
            if publisher is None:
                try:
                    publisher = self._session.declare_publisher(key, **self._publisher_options)
                except zenoh.ZError as exc:
                    raise ValueError(f"cannot publish on {key!r}: {_reason(exc)}") from None
                self._publishers[key] = publisher
            return publisher

    def _count_received(self, key: str, size: int, *, decoded: bool, refused: bool = False,
                        signature: bool = False) -> None:
        with self._lock:
            c = self._counters.get(key)
            if c is None:
                c = self._counters[key] = [0] * len(COUNTER_NAMES)
            c[_RECEIVED] += 1
            c[_BYTES_RECEIVED] += size
            if signature:
                c[_SIGNATURE_REJECTED] += 1
            elif refused:
                c[_REJECTED] += 1
            elif not decoded:
                c[_DECODE_ERRORS] += 1
