"""A seeded, reproducible link-impairment model, one for every transport.

A :class:`Link` is one directed link (or stream class) in *sim time*: the
transport offers frames when they are sent and asks what has arrived by a
given time. Nothing here sleeps, reads a clock or knows the transport, so an
in-memory sweep and a Zenoh run through the same links are one experiment.
An offered frame goes through, in order:

1. **loss**: :class:`NoLoss`, :class:`Bernoulli` (independent) or
   :class:`GilbertElliott` (two-state Markov chain stepped once per offered
   frame, starting Good); a lost frame counts in ``lost``.
2. **bandwidth** (:class:`TokenBucket`, optional): a frame of n bytes costs 8n
   bits; tokens accrue at ``rate_bps`` up to ``burst_bits``. A frame that does
   not fit waits in a FIFO of ``queue_limit_frames`` and leaves at the exact
   sim time its tokens are there; a frame arriving at a full queue drops the
   OLDEST waiting one (``queue_drops``). Bits leaving in any window of length W
   are at most ``burst_bits + rate_bps * W``: ``bps_peak <= rate_bps + burst_bits / W``.
3. **latency** (:class:`LatencyModel`): arrival = departure + ``latency_s`` + J,
   J ~ Uniform[0, ``jitter_s``) per frame, so frames can overtake each other;
   with ``preserve_order`` (a serial byte pipe) a frame is held until the one
   before it has arrived, which keeps it in [latency, latency + jitter] too.

Randomness: numpy ``Generator`` (PCG64) streams from
``SeedSequence(seed, spawn_key=sha256(name))``, one for loss and one for
jitter: links with one seed and different names share no draws, the jitter
does not change which frames are lost, and a run is reproducible bit for bit.
:class:`NoLoss` and zero jitter draw nothing; ``LinkConfig()`` (profile
``perfect``) delivers every frame at its send time in offer order, exactly as
no link model. :func:`frame_wire_size` sizes a raw MAVLink 2 frame from its
header; ``MavlinkCodec.frame_size(message)`` sizes a message's (add
:data:`SIGNATURE_LEN` when the link signs).
"""

from __future__ import annotations

import hashlib
import heapq
import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from numbers import Integral
from typing import TYPE_CHECKING, Any, NamedTuple

from comms.mavlink_layout import MAGIC_V2, MAX_FRAME_LEN, SIGNATURE_LEN, announced_length

if TYPE_CHECKING:
    import numpy as np

__all__ = [
    "PROFILES", "SIGNATURE_LEN", "Bernoulli", "Delivery", "GilbertElliott", "LatencyModel", "Link", "LinkConfig",
    "LinkCounters", "LinkProfile", "LossModel", "NoLoss", "TokenBucket", "frame_wire_size",
]

_BLOCK = 4096  # uniforms drawn per refill of a stream's buffer (does not change the sequence)


def frame_wire_size(frame: bytes | bytearray | memoryview) -> int:
    """On-wire bytes of a MAVLink 2 frame: 10 header + payload length (byte 1) + 2 CRC,
    + 13 when the signed flag (byte 2, bit 0) is set, appended yet or not; ValueError otherwise."""
    if len(frame) < 3 or frame[0] != MAGIC_V2:
        raise ValueError(f"not a MAVLink 2 frame: {bytes(frame[:3])!r}")
    return announced_length(frame)


def _probability(value: float, name: str) -> None:
    if not (isinstance(value, (int, float)) and 0.0 <= value <= 1.0):
        raise ValueError(f"{name} = {value!r}: a probability in [0, 1]")


def _non_negative(value: float, name: str, positive: bool = False) -> None:
    ok = isinstance(value, (int, float)) and math.isfinite(value) and (value > 0 if positive else value >= 0)
    if not ok:
        raise ValueError(f"{name} = {value!r}: a finite number {'> 0' if positive else '>= 0'}")


# --- configuration ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class NoLoss:
    """Every frame passes the loss stage; draws nothing."""


@dataclass(frozen=True)
class Bernoulli:
    """Each offered frame lost independently with ``loss_probability``."""

    loss_probability: float

    def __post_init__(self) -> None:
        _probability(self.loss_probability, "loss_probability")


@dataclass(frozen=True)
class GilbertElliott:
    """Two-state Markov loss (Good/Bad), one step per offered frame.

    A frame is lost with ``loss_good`` or ``loss_bad`` according to the current
    state, then the chain moves (Good -> Bad with ``p_good_to_bad``, Bad ->
    Good with ``p_bad_to_good``). Stationary loss:
    ``(p_bg * loss_good + p_gb * loss_bad) / (p_gb + p_bg)``; with
    ``loss_bad = 1, loss_good = 0`` a burst of losses is a Bad sojourn, of mean
    length ``1 / p_bad_to_good`` frames. Two draws per frame.
    """

    p_good_to_bad: float
    p_bad_to_good: float
    loss_good: float = 0.0
    loss_bad: float = 1.0

    def __post_init__(self) -> None:
        for name in ("p_good_to_bad", "p_bad_to_good", "loss_good", "loss_bad"):
            _probability(getattr(self, name), name)

    @property
    def stationary_loss(self) -> float:
        total = self.p_good_to_bad + self.p_bad_to_good
        if total == 0.0:
            return self.loss_good  # the chain never leaves Good, where it starts
        return (self.p_bad_to_good * self.loss_good + self.p_good_to_bad * self.loss_bad) / total


LossModel = NoLoss | Bernoulli | GilbertElliott


@dataclass(frozen=True)
class LatencyModel:
    """Arrival = departure + ``latency_s`` + Uniform[0, ``jitter_s``) (no draw when ``jitter_s`` is 0).

    ``preserve_order``: a frame never arrives before the one offered before it
    (held until then), as on a serial radio; otherwise jitter reorders frames.
    """

    latency_s: float = 0.0
    jitter_s: float = 0.0
    preserve_order: bool = False

    def __post_init__(self) -> None:
        _non_negative(self.latency_s, "latency_s")
        _non_negative(self.jitter_s, "jitter_s")


@dataclass(frozen=True)
class TokenBucket:
    """Bandwidth cap: ``rate_bps`` of frame bits, bursts of ``burst_bits``, a FIFO of ``queue_limit_frames``.

    ``burst_bits`` must hold the largest frame offered (8 * 280 bits holds
    any MAVLink 2 frame); ``queue_limit_frames = 0`` drops every frame that
    does not fit at once. The bucket starts full.
    """

    rate_bps: float
    burst_bits: float
    queue_limit_frames: int

    def __post_init__(self) -> None:
        _non_negative(self.rate_bps, "rate_bps", positive=True)
        _non_negative(self.burst_bits, "burst_bits", positive=True)
        if isinstance(self.queue_limit_frames, bool) or not isinstance(self.queue_limit_frames, int) \
                or self.queue_limit_frames < 0:
            raise ValueError(f"queue_limit_frames = {self.queue_limit_frames!r}: an integer >= 0")


@dataclass(frozen=True)
class LinkConfig:
    """Loss -> bandwidth -> latency; ``rate_window_s`` is the sliding window of ``bps_peak``."""

    loss: LossModel = NoLoss()
    latency: LatencyModel = LatencyModel()
    bandwidth: TokenBucket | None = None
    rate_window_s: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.loss, (NoLoss, Bernoulli, GilbertElliott)):
            raise TypeError(f"loss = {self.loss!r}: NoLoss, Bernoulli or GilbertElliott")
        _non_negative(self.rate_window_s, "rate_window_s", positive=True)

    @property
    def is_perfect(self) -> bool:
        """True when the link delivers every frame at its send time, in order."""
        return (isinstance(self.loss, NoLoss) and self.bandwidth is None
                and self.latency.latency_s == 0.0 and self.latency.jitter_s == 0.0)


# --- the link ---------------------------------------------------------------------------------------


class _Uniforms:
    """Uniform [0, 1) doubles from one generator, drawn in blocks (same sequence as one at a time)."""

    def __init__(self, seed_sequence: np.random.SeedSequence) -> None:
        import numpy as np

        self._rng = np.random.Generator(np.random.PCG64(seed_sequence))
        self._buffer: list[float] = []
        self._next = 0

    def __call__(self) -> float:
        if self._next == len(self._buffer):
            self._buffer = self._rng.random(_BLOCK).tolist()
            self._next = 0
        value = self._buffer[self._next]
        self._next += 1
        return value


def _seed_sequences(seed: int, name: str) -> list[np.random.SeedSequence]:
    if isinstance(seed, bool) or not isinstance(seed, Integral) or seed < 0:  # numpy's integers are Integral
        raise ValueError(f"seed = {seed!r}: an integer >= 0")
    import numpy as np  # when a link is made: a process that makes none (a perfect-link fleet) never loads numpy

    digest = hashlib.sha256(name.encode("utf-8")).digest()
    spawn_key = tuple(int.from_bytes(digest[i:i + 4], "little") for i in range(0, 16, 4))
    return np.random.SeedSequence(int(seed), spawn_key=spawn_key).spawn(2)  # [loss, jitter]


class Delivery(NamedTuple):
    arrival_s: float
    departure_s: float  # when it left the bandwidth queue (its offer time without a cap)
    offered_s: float
    payload: Any


@dataclass
class LinkCounters:
    """Frames: offered = lost + queue_drops + queued + in flight + delivered. Bits are 8 * wire bytes."""

    offered: int = 0
    lost: int = 0
    queue_drops: int = 0
    departed: int = 0
    delivered: int = 0
    bits_departed: int = 0
    bits_delivered: int = 0


@dataclass(slots=True)
class _Pending:
    bits: int
    offered_s: float
    payload: Any
    index: int


class Link:
    """One directed link of ``config``; its random streams come from (``seed``, ``name``).

    Times are sim seconds and must not go backwards across calls.
    ``offer(frame_or_size, payload, now_s)`` takes a raw MAVLink frame (sized
    with :func:`frame_wire_size`) or a size in bytes; ``deliver_until(now_s)``
    returns the payloads arrived by ``now_s``, in arrival order (ties in offer
    order); :meth:`deliver_timed_until` returns them as :class:`Delivery`.
    """

    def __init__(self, config: LinkConfig, seed: int, name: str = "link") -> None:
        self.config = config
        self.name = name
        self.counters = LinkCounters()
        loss_seq, jitter_seq = _seed_sequences(seed, name)
        self._loss_draw = _Uniforms(loss_seq)
        self._jitter_draw = _Uniforms(jitter_seq)
        self._bad = False  # Gilbert-Elliott state; starts Good
        self._clock_s: float | None = None
        self._start_s: float | None = None
        self._offers = 0
        bucket = config.bandwidth
        self._tokens = float(bucket.burst_bits) if bucket else 0.0
        self._tokens_at_s = 0.0
        self._queue: deque[_Pending] = deque()
        self._in_flight: list[tuple[float, int, float, _Pending]] = []  # heap of (arrival, offer index, ...)
        self._last_arrival_s = -math.inf
        self._window: deque[tuple[float, int]] = deque()
        self._window_bits = 0
        self._peak_bits = 0
        lat = config.latency
        # no cap and no delay: a frame that is not lost arrives when offered, in offer order
        self._direct = bucket is None and lat.latency_s == 0.0 and lat.jitter_s == 0.0
        self._bernoulli_p = config.loss.loss_probability if isinstance(config.loss, Bernoulli) else None

    # -- time ----------------------------------------------------------------------------------------

    def _tick(self, now_s: float) -> None:
        if not math.isfinite(now_s):
            raise ValueError(f"now_s = {now_s!r}: a finite sim time")
        if self._clock_s is not None and now_s < self._clock_s:
            raise ValueError(f"now_s = {now_s!r} is before the link's clock {self._clock_s!r}")
        if self._clock_s is None:
            self._tokens_at_s = now_s
        self._clock_s = now_s
        self._drain_queue(now_s)

    # -- stages --------------------------------------------------------------------------------------

    def _is_lost(self) -> bool:
        loss = self.config.loss
        if isinstance(loss, NoLoss):
            return False
        if isinstance(loss, Bernoulli):
            return self._loss_draw() < loss.loss_probability
        lost = self._loss_draw() < (loss.loss_bad if self._bad else loss.loss_good)
        if self._loss_draw() < (loss.p_bad_to_good if self._bad else loss.p_good_to_bad):
            self._bad = not self._bad
        return lost

    def _head_ready_s(self) -> float:
        """When the queue head's tokens are there (tokens accrue from ``_tokens`` at ``_tokens_at_s``)."""
        bucket = self.config.bandwidth
        assert bucket is not None
        deficit = self._queue[0].bits - self._tokens
        return self._tokens_at_s if deficit <= 0 else self._tokens_at_s + deficit / bucket.rate_bps

    def _drain_queue(self, now_s: float) -> None:
        """Release queued frames whose tokens accrue by ``now_s``, each at the exact time they do."""
        bucket = self.config.bandwidth
        if bucket is None:
            return
        while self._queue:
            ready_s = self._head_ready_s()
            if ready_s > now_s:
                break
            head = self._queue.popleft()
            self._tokens = max(0.0, self._tokens - head.bits) if ready_s == self._tokens_at_s else 0.0
            self._tokens_at_s = ready_s
            self._depart(head, ready_s)
        if now_s > self._tokens_at_s:
            self._tokens = min(bucket.burst_bits, self._tokens + (now_s - self._tokens_at_s) * bucket.rate_bps)
            self._tokens_at_s = now_s

    def _count_departure(self, departure_s: float, bits: int) -> None:
        c = self.counters
        c.departed += 1
        c.bits_departed += bits
        window = self._window
        window.append((departure_s, bits))
        self._window_bits += bits
        horizon = departure_s - self.config.rate_window_s
        while window[0][0] <= horizon:
            self._window_bits -= window.popleft()[1]
        if self._window_bits > self._peak_bits:
            self._peak_bits = self._window_bits

    def _depart(self, item: _Pending, departure_s: float) -> None:
        self._count_departure(departure_s, item.bits)
        lat = self.config.latency
        arrival_s = departure_s + lat.latency_s
        if lat.jitter_s > 0.0:
            arrival_s += lat.jitter_s * self._jitter_draw()
        if lat.preserve_order:
            arrival_s = max(arrival_s, self._last_arrival_s)
            self._last_arrival_s = arrival_s
        heapq.heappush(self._in_flight, (arrival_s, item.index, departure_s, item))

    # -- the transport's side ------------------------------------------------------------------------

    def offer(self, frame_or_size: bytes | bytearray | memoryview | int, payload: Any, now_s: float) -> None:
        """Offer one frame (raw MAVLink bytes, or its wire size in bytes) carrying ``payload`` at ``now_s``."""
        if isinstance(frame_or_size, (bytes, bytearray, memoryview)):
            size = frame_wire_size(frame_or_size)
        elif isinstance(frame_or_size, Integral) and not isinstance(frame_or_size, bool) \
                and frame_or_size > 0:
            size = int(frame_or_size)
        else:
            raise ValueError(f"frame_or_size = {frame_or_size!r}: frame bytes or a size in bytes > 0")
        bits = 8 * size
        bucket = self.config.bandwidth
        if bucket is not None and bits > bucket.burst_bits:
            raise ValueError(f"a {size}-byte frame ({bits} bits) can never fit burst_bits = {bucket.burst_bits}")
        self._tick(now_s)
        if self._start_s is None:
            self._start_s = now_s
        self.counters.offered += 1
        item = _Pending(bits, now_s, payload, self._offers)
        self._offers += 1
        if self._is_lost():
            self.counters.lost += 1
            return
        if bucket is None:
            self._depart(item, now_s)
        elif not self._queue and self._tokens >= bits:
            self._tokens -= bits
            self._depart(item, now_s)
        else:
            self._queue.append(item)
            if len(self._queue) > bucket.queue_limit_frames:
                self._queue.popleft()  # the oldest waiting frame (the new one itself when the limit is 0)
                self.counters.queue_drops += 1

    @property
    def direct(self) -> bool:
        """True when the link neither caps nor delays: a frame is lost or arrives when offered."""
        return self._direct

    def pass_through(self, size_bytes: int, now_s: float) -> bool:
        """A direct link's offer and, unless lost, its delivery at ``now_s`` in one step (the same
        draws and counts as :meth:`offer` then :meth:`deliver_until`); True when it arrives."""
        clock = self._clock_s
        if clock is None:
            self._start_s = now_s
        elif not now_s >= clock:
            self._tick(now_s)  # raises
        self._clock_s = now_s
        c = self.counters
        c.offered += 1
        self._offers += 1
        p = self._bernoulli_p
        if (self._loss_draw() < p) if p is not None else self._is_lost():
            c.lost += 1
            return False
        bits = 8 * size_bytes
        self._count_departure(now_s, bits)
        c.delivered += 1
        c.bits_delivered += bits
        return True

    def refuse(self) -> None:
        """Count a frame offered and lost outside the loss model (a cut link); draws nothing."""
        self.counters.offered += 1
        self.counters.lost += 1

    def deliver_timed_until(self, now_s: float) -> list[Delivery]:
        """Every frame arrived by ``now_s`` (inclusive) and not yet returned, in arrival order."""
        self._tick(now_s)
        out: list[Delivery] = []
        heap, c = self._in_flight, self.counters
        while heap and heap[0][0] <= now_s:
            arrival_s, _, departure_s, item = heapq.heappop(heap)
            out.append(Delivery(arrival_s, departure_s, item.offered_s, item.payload))
            c.delivered += 1
            c.bits_delivered += item.bits
        return out

    def deliver_until(self, now_s: float) -> list[Any]:
        """The payloads of :meth:`deliver_timed_until`."""
        return [d.payload for d in self.deliver_timed_until(now_s)]

    def next_event_s(self) -> float | None:
        """The next sim time something happens without a new offer (an arrival or a queue departure)."""
        times = [self._in_flight[0][0]] if self._in_flight else []
        if self._queue:
            times.append(self._head_ready_s())
        return min(times) if times else None

    # -- measures ------------------------------------------------------------------------------------

    @property
    def clock_s(self) -> float | None:
        """The latest sim time the link was told (None before the first call)."""
        return self._clock_s

    @property
    def pending(self) -> bool:
        """True while a frame is queued or in flight."""
        return bool(self._in_flight or self._queue)

    @property
    def queued(self) -> int:
        return len(self._queue)

    @property
    def in_flight(self) -> int:
        return len(self._in_flight)

    @property
    def bps_mean(self) -> float:
        """Bits that left the bucket / (latest time told - first offer time); 0 before time has passed."""
        if self._start_s is None or self._clock_s is None or self._clock_s <= self._start_s:
            return 0.0
        return self.counters.bits_departed / (self._clock_s - self._start_s)

    @property
    def bps_peak(self) -> float:
        """Most bits that left the bucket in any window (t - W, t] / W, W = ``config.rate_window_s``."""
        return self._peak_bits / self.config.rate_window_s


# --- named profiles ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class LinkProfile:
    """A named :class:`LinkConfig` and the source of its numbers (nominal figures, not measurements).

    Rates count frame bits, 8 per byte: a UART at B baud 8N1 carries 0.8 B.
    Gilbert-Elliott steps per offered frame; its time scales are given at 100 frames/s.
    """

    name: str
    config: LinkConfig
    source: str


def _radio(rate_bps: float, loss: float, latency_s: float, jitter_s: float, queue: int) -> LinkConfig:
    """A serial-style radio: Bernoulli loss, in-order delivery, a bucket one maximal frame deep
    (so no window of W carries more than rate * W + 2,240 bits)."""
    return LinkConfig(Bernoulli(loss), LatencyModel(latency_s, jitter_s, preserve_order=True),
                      TokenBucket(rate_bps, 8 * MAX_FRAME_LEN, queue))


PROFILES: Mapping[str, LinkProfile] = {p.name: p for p in (
    LinkProfile("perfect", LinkConfig(), "No impairment: the same as no link model."),
    LinkProfile("sik_57k6", _radio(46_080, 0.01, 0.02, 0.03, 16),
                "SiK-firmware radio (3DR/Holybro/RFD900 class) at its default SERIAL_SPEED 57 (57,600 baud "
                "8N1 = 46,080 frame bit/s; the 64 kbit/s default AIR_SPEED is shared by both directions "
                "under TDM, so ~25-30 kbit/s each when both are busy). TDM transmit windows (MAX_WINDOW "
                "default 131 ms) give tens of ms; 1 % CRC-rejected packets at moderate range; 16 frames "
                "~ the radio's few-kB serial buffer."),
    LinkProfile("radio_9k6", _radio(7_680, 0.02, 0.04, 0.06, 8),
                "Long-range serial modem at 9,600 baud (SiK/RFD900 at a low air rate, ~10 kbit/s 900 MHz "
                "modems): 7,680 frame bit/s; latency and loss a step above sik_57k6."),
    LinkProfile("lora_sf7", _radio(5_469, 0.05, 0.08, 0.04, 8),
                "LoRa SF7 / 125 kHz / CR 4/5: Rb = SF * BW / 2^SF * 4/(4+CR) = 5,468.75 bit/s (Semtech "
                "SX127x datasheet); preamble + header (~20 symbols of 1.024 ms) and turnaround in the "
                "80-120 ms. No regulatory duty cycle (EU 868 MHz 1 % would cap the mean at ~55 bit/s)."),
    LinkProfile("cellular", LinkConfig(
        GilbertElliott(p_good_to_bad=1 / 3000, p_bad_to_good=1 / 50, loss_good=0.001, loss_bad=1.0),
        LatencyModel(latency_s=0.05, jitter_s=0.05), TokenBucket(1_000_000, 10 * 1500 * 8, 1000)),
                "LTE uplink, conservative 1 Mbit/s (cell edge, shared cell), 50-100 ms one way through the "
                "core and a relay; outages (Gilbert-Elliott) at 100 frames/s: mean 0.5 s every ~30 s, 0.1 % "
                "loss between, ~1.7 % overall. UDP: jitter may reorder."),
)}
