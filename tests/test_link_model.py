"""comms.link_model: loss, bandwidth and latency statistics, reproducibility and MAVLink frame sizes.

Statistical tolerances are 4 standard deviations of the estimator for the
run length (binomial, or a two-state Markov chain's asymptotic variance), so a
correct model fails one of them with probability below ~1e-4; the seeds are
fixed, so the outcome is in fact deterministic.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from comms.link_model import (
    PROFILES,
    SIGNATURE_LEN,
    Bernoulli,
    GilbertElliott,
    LatencyModel,
    Link,
    LinkConfig,
    NoLoss,
    TokenBucket,
    frame_wire_size,
)
from comms.mavlink_codec import MavlinkCodec
from comms.messages import UsvStateMsg

SIGMAS = 4.0


def offer_all(link: Link, n: int, dt_s: float = 0.001, size: int = 40) -> None:
    for i in range(n):
        link.offer(size, i, i * dt_s)


def lost_mask(link: Link, n: int, dt_s: float = 0.001) -> np.ndarray:
    """Offer frames 0..n-1 at i * dt_s and return which were lost."""
    offer_all(link, n, dt_s)
    delivered = np.zeros(n, dtype=bool)
    delivered[link.deliver_until(n * dt_s + 10.0)] = True
    return ~delivered


def runs_of_true(mask: np.ndarray) -> np.ndarray:
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return edges[1::2] - edges[0::2]


# --- perfect link -----------------------------------------------------------------------------------


def test_perfect_link_delivers_everything_at_its_send_time_in_order() -> None:
    link = Link(PROFILES["perfect"].config, seed=7, name="usv1/cmd")
    assert link.config.is_perfect
    times = [0.0, 0.0, 0.01, 0.01, 0.01, 0.5, 2.0]
    for i, t in enumerate(times):
        link.offer(100, i, t)
        got = link.deliver_timed_until(t)
        assert [d.payload for d in got] == [i]
        assert got[0].arrival_s == t and got[0].departure_s == t
    for i in range(1000):  # many frames at once come back in offer order
        link.offer(280, i, 3.0)
    assert link.deliver_until(3.0) == list(range(1000))
    c = link.counters
    assert (c.offered, c.delivered, c.lost, c.queue_drops) == (1007, 1007, 0, 0)
    assert c.bits_delivered == 8 * (100 * 7 + 280 * 1000)


def test_nothing_arrives_before_its_time_and_time_cannot_go_back() -> None:
    link = Link(LinkConfig(latency=LatencyModel(latency_s=0.1)), seed=1)
    link.offer(50, "a", 1.0)
    assert link.deliver_until(1.0999) == [] and link.next_event_s() == pytest.approx(1.1)
    assert link.deliver_until(1.1) == ["a"]
    with pytest.raises(ValueError):
        link.offer(50, "b", 0.5)


# --- loss -------------------------------------------------------------------------------------------


def test_bernoulli_loss_ratio_within_binomial_tolerance() -> None:
    n, p = 100_000, 0.1
    lost = lost_mask(Link(LinkConfig(loss=Bernoulli(p)), seed=3, name="bern"), n)
    tolerance = SIGMAS * math.sqrt(p * (1 - p) / n)
    assert abs(lost.mean() - p) < tolerance


def _markov_sigma(ge: GilbertElliott, n: int) -> float:
    """Standard deviation of the loss ratio of n frames: the state chain's part + the per-frame draws."""
    pi_bad = ge.p_good_to_bad / (ge.p_good_to_bad + ge.p_bad_to_good)
    lam = 1.0 - ge.p_good_to_bad - ge.p_bad_to_good  # the chain's second eigenvalue
    chain = (ge.loss_bad - ge.loss_good) ** 2 * pi_bad * (1 - pi_bad) * (1 + lam) / (1 - lam)
    draws = pi_bad * ge.loss_bad * (1 - ge.loss_bad) + (1 - pi_bad) * ge.loss_good * (1 - ge.loss_good)
    return math.sqrt((chain + draws) / n)


def test_gilbert_elliott_burst_length_and_stationary_loss() -> None:
    n = 200_000
    ge = GilbertElliott(p_good_to_bad=0.01, p_bad_to_good=0.2, loss_good=0.0, loss_bad=1.0)
    lost = lost_mask(Link(LinkConfig(loss=ge), seed=11, name="ge"), n)
    assert abs(lost.mean() - ge.stationary_loss) < SIGMAS * _markov_sigma(ge, n)
    bursts = runs_of_true(lost)  # a Bad sojourn: geometric, mean 1/p, sd sqrt(1-p)/p
    p = ge.p_bad_to_good
    assert len(bursts) > 1000
    assert abs(bursts.mean() - 1 / p) < SIGMAS * math.sqrt(1 - p) / p / math.sqrt(len(bursts))


def test_gilbert_elliott_stationary_loss_with_partial_loss_in_both_states() -> None:
    n = 200_000
    ge = GilbertElliott(p_good_to_bad=0.02, p_bad_to_good=0.1, loss_good=0.02, loss_bad=0.7)
    assert ge.stationary_loss == pytest.approx((0.1 * 0.02 + 0.02 * 0.7) / 0.12)
    lost = lost_mask(Link(LinkConfig(loss=ge), seed=12, name="ge2"), n)
    assert abs(lost.mean() - ge.stationary_loss) < SIGMAS * _markov_sigma(ge, n)


# --- latency ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("preserve_order", [False, True])
def test_latency_and_jitter_bounds_and_reordering(preserve_order: bool) -> None:
    latency, jitter, n = 0.05, 0.02, 5000
    link = Link(LinkConfig(latency=LatencyModel(latency, jitter, preserve_order)), seed=5, name="lat")
    got = []
    for i in range(n + 100):  # deliver as we go: each call returns only what arrived by then
        if i < n:
            link.offer(40, i, i * 0.001)
        step = link.deliver_timed_until(i * 0.001)
        assert all(d.arrival_s <= i * 0.001 for d in step)
        got += step
    assert len(got) == n
    arrivals = np.array([d.arrival_s for d in got])
    delays = arrivals - np.array([d.offered_s for d in got])
    assert np.all(np.diff(arrivals) >= 0)  # returned in arrival order
    assert delays.min() >= latency - 1e-12 and delays.max() <= latency + jitter + 1e-12
    order = [d.payload for d in got]
    if preserve_order:
        assert order == list(range(n))
    else:
        assert order != list(range(n)) and sorted(order) == list(range(n))
        # Uniform jitter: mean delay latency + jitter / 2 within 4 sd (jitter / sqrt(12 n)).
        assert abs(delays.mean() - (latency + jitter / 2)) < SIGMAS * jitter / math.sqrt(12 * n)


# --- bandwidth --------------------------------------------------------------------------------------


def test_token_bucket_peak_rate_bound_over_any_window() -> None:
    """Bits leaving in any window (t - W, t] <= burst + rate * W, so bps_peak <= rate + burst / W."""
    rate, burst, window = 20_000.0, 4 * 2240.0, 1.0
    config = LinkConfig(bandwidth=TokenBucket(rate, burst, queue_limit_frames=50), rate_window_s=window)
    link = Link(config, seed=2, name="bw")
    rng = np.random.default_rng(99)
    t, sizes = 0.0, {}
    for i in range(6000):  # ~2x the rate on average, in bursts
        t += float(rng.exponential(0.01)) if i % 50 else 0.5
        sizes[i] = int(rng.integers(20, 281))
        link.offer(sizes[i], i, t)
    got = link.deliver_timed_until(t + 100.0)
    assert link.counters.queue_drops > 0 and link.queued == 0
    departures = np.array([d.departure_s for d in got])
    bits = np.array([8 * sizes[d.payload] for d in got])
    assert np.all(np.diff(departures) >= 0)  # FIFO, no latency configured
    cumulative = np.concatenate(([0], np.cumsum(bits)))
    first_in_window = np.searchsorted(departures, departures - window, side="right")
    in_window = cumulative[1:] - cumulative[first_in_window]
    assert in_window.max() <= burst + rate * window + 1e-6
    assert link.bps_peak == pytest.approx(in_window.max() / window)
    assert link.bps_peak <= rate + burst / window + 1e-6
    assert link.bps_peak > 0.9 * rate  # saturated: the bound is nearly reached
    assert link.counters.bits_departed == bits.sum() == link.counters.bits_delivered


def test_queue_drops_only_when_full_and_drop_the_oldest() -> None:
    frame_bits = 8 * 280
    bucket = TokenBucket(rate_bps=frame_bits, burst_bits=frame_bits, queue_limit_frames=3)  # 1 frame/s
    link = Link(LinkConfig(bandwidth=bucket), seed=0)
    for i in range(10):
        queued_before, drops_before = link.queued, link.counters.queue_drops
        link.offer(280, i, 0.0)
        full = queued_before == bucket.queue_limit_frames
        assert link.counters.queue_drops == drops_before + (1 if full else 0)
    assert link.counters.queue_drops == 6 and link.queued == 3
    got = link.deliver_timed_until(10.0)
    assert [d.payload for d in got] == [0, 7, 8, 9]  # 1..6 were the oldest waiting when each arrived
    assert [d.departure_s for d in got] == pytest.approx([0.0, 1.0, 2.0, 3.0])
    # A queue of 0 frames: whatever does not fit at once is dropped.
    link0 = Link(LinkConfig(bandwidth=TokenBucket(frame_bits, frame_bits, 0)), seed=0)
    for i in range(3):
        link0.offer(280, i, 0.0)
    link0.offer(280, 3, 1.0)
    assert link0.deliver_until(5.0) == [0, 3] and link0.counters.queue_drops == 2


def test_a_frame_larger_than_the_bucket_is_refused() -> None:
    link = Link(LinkConfig(bandwidth=TokenBucket(1000, 800, 4)), seed=0)
    with pytest.raises(ValueError):
        link.offer(101, None, 0.0)
    assert link.counters.offered == 0


# --- reproducibility --------------------------------------------------------------------------------


def _run(seed: int, name: str = "usv1/state", jitter_s: float | None = None) -> list[tuple]:
    config = PROFILES["cellular"].config
    if jitter_s is not None:
        config = LinkConfig(loss=config.loss, latency=LatencyModel(0.05, jitter_s), bandwidth=config.bandwidth)
    link = Link(config, seed=seed, name=name)
    for i in range(20_000):
        link.offer(60 + i % 200, i, i * 0.01)
    return [(d.arrival_s, d.payload) for d in link.deliver_timed_until(1e3)]


def test_same_seed_same_run_different_seed_or_name_different() -> None:
    a = _run(1)
    assert a == _run(1)
    assert a != _run(2)
    assert a != _run(1, name="usv2/state")
    # The loss stream does not depend on the jitter: the same frames are lost.
    assert {p for _, p in a} == {p for _, p in _run(1, jitter_s=0.0)}


def test_counters_add_up() -> None:
    link = Link(PROFILES["lora_sf7"].config, seed=4, name="lora")
    offer_all(link, 3000, dt_s=0.02, size=60)  # 24 kbit/s offered into 5.5 kbit/s
    link.deliver_until(60.5)
    c = link.counters
    assert c.lost > 0 and c.queue_drops > 0
    assert c.offered == c.lost + c.queue_drops + link.queued + link.in_flight + c.delivered
    bucket = link.config.bandwidth
    assert link.bps_mean <= bucket.rate_bps + bucket.burst_bits / 60.5  # over the 60.5 s told


# --- MAVLink frame sizes ----------------------------------------------------------------------------


def test_frame_size_of_real_mavlink2_frames() -> None:
    codec = MavlinkCodec(250, 1)
    message = UsvStateMsg(sysid=3, time_s=1.25, x_m=10.0, y_m=-2.0, yaw_rad=0.3, surge_m_s=1.0,
                          sway_m_s=0.0, yaw_rate_rad_s=0.0)
    frame = codec.encode(message)
    assert frame_wire_size(frame) == len(frame) == codec.frame_size(message)
    heartbeat = codec.heartbeat(mavlink2.MAV_TYPE_SURFACE_BOAT, mavlink2.MAV_STATE_ACTIVE, 0)
    assert frame_wire_size(heartbeat) == len(heartbeat)
    flagged = bytearray(heartbeat)
    flagged[2] |= mavlink2.MAVLINK_IFLAG_SIGNED
    assert frame_wire_size(bytes(flagged)) == len(heartbeat) + SIGNATURE_LEN == len(heartbeat) + 13
    # A frame pymavlink signed carries its 13 bytes, which the size counts once.
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.link_id = bytes(32), True, 0
    signed = mavlink2.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3).pack(mav)
    assert frame_wire_size(signed) == len(signed)
    link = Link(LinkConfig(), seed=0)
    link.offer(frame, "f", 0.0)
    assert link.counters.bits_departed == 8 * len(frame)
    with pytest.raises(ValueError):
        frame_wire_size(b"\x00\x01\x02\x03")


def test_config_validation() -> None:
    for bad in (lambda: Bernoulli(1.5), lambda: GilbertElliott(-0.1, 0.5), lambda: LatencyModel(-1.0),
                lambda: TokenBucket(0.0, 100, 1), lambda: TokenBucket(100, 100, -1),
                lambda: Link(LinkConfig(), seed=-1)):
        with pytest.raises(ValueError):
            bad()
    assert isinstance(LinkConfig().loss, NoLoss)


def test_profiles() -> None:
    assert set(PROFILES) == {"perfect", "sik_57k6", "radio_9k6", "lora_sf7", "cellular"}
    assert PROFILES["perfect"].config.is_perfect
    assert PROFILES["sik_57k6"].config.bandwidth.rate_bps == 57_600 * 8 / 10  # 8N1 UART
    assert PROFILES["radio_9k6"].config.bandwidth.rate_bps == 9_600 * 8 / 10
    assert PROFILES["lora_sf7"].config.bandwidth.rate_bps == pytest.approx(7 * 125e3 / 2**7 * 4 / 5, abs=1)
    latency = PROFILES["cellular"].config.latency
    assert (latency.latency_s, latency.latency_s + latency.jitter_s) == (0.05, 0.1)
    assert PROFILES["cellular"].config.loss.stationary_loss == pytest.approx(0.0174, abs=1e-4)
    for profile in PROFILES.values():
        assert profile.source
        bucket = profile.config.bandwidth
        assert bucket is None or bucket.burst_bits >= 8 * 280  # any MAVLink 2 frame fits
