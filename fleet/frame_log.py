"""The frames the ``fleet up`` launcher hears, sorted as a receiver sorts them.

The launcher hears every key of the fleet and puts each payload through the
checks every receiver applies (:meth:`comms.wire.FleetWire.decode`: a key the
fleet writes, the signing policy, a readable frame of the stream's message
from the sender the key names, plausible values), in two halves as a
receiver's bus does: :meth:`FrameLog.verifier` is the Zenoh callback's part
(the key and the signing policy, as cheap as before), :meth:`FrameLog.take_all`
the launcher loop's (the decode), so the router's receive threads do no more
work than they did. Both outcomes are kept:

* a payload that passes: each of its frames goes into ``fleet.tlog`` and is
  counted per MAVLink source (``frames_by_source`` in metrics.json);
* a payload that is refused: counted per reason (:data:`REASONS`), and the
  first :data:`RECORDS_PER_REASON` of each reason written, marked with their
  key and why, to ``refused-frames.jsonl`` (``frames_refused`` in
  metrics.json; docs/run-folder.md). Never into the tlog.

So neither the tlog nor ``frames_by_source`` holds a frame a receiver would
refuse: a genuine frame replayed on ``fleet/F/02/actuator``, or an unsigned
RADIO_STATUS forged as a vehicle, is counted here and nowhere else.
"""

from __future__ import annotations

import json
import threading
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from comms.loss import SequenceTracker
from comms.mavlink_codec import CodecError
from comms.mavlink_layout import COMPID_OFFSET, SEQUENCE_OFFSET, SYSID_OFFSET, frames_by_length
from comms.signing import REASONS as SIGNING_REASONS
from comms.signing import SignatureRejected
from comms.validation import RejectedMessage
from comms.wire import FleetWire, NonCanonicalKey
from gcs.tlog import TlogWriter

REFUSED_FILE_NAME = "refused-frames.jsonl"
NON_CANONICAL_KEY, REJECTED, DECODE_ERROR = "non_canonical_key", "rejected", "decode_error"
REASONS = (NON_CANONICAL_KEY, *SIGNING_REASONS, REJECTED, DECODE_ERROR)
RECORDS_PER_REASON = 1000  # refused payloads written per reason; past it they are only counted (a flood)
RECORD_PAYLOAD_MAX_BYTES = 280  # the longest MAVLink 2 frame; a longer payload is written cut, with its length
RECORD_KEY_MAX_CHARS = 256


def refusal_reason(exc: ValueError) -> str:
    """The :data:`REASONS` entry of what ``FleetWire.decode`` raised."""
    if isinstance(exc, NonCanonicalKey):
        return NON_CANONICAL_KEY
    if isinstance(exc, SignatureRejected):
        return exc.reason
    if isinstance(exc, RejectedMessage):
        return REJECTED
    return DECODE_ERROR


class FrameLog:
    """``wire``'s checks on every payload the launcher hears: accepted frames into the tlog and counted per
    source; refused payloads counted and recorded apart.

    :meth:`take` and :meth:`take_all` are called from one thread (the launcher's loop); :meth:`refused`
    from any (the Zenoh callbacks too), under a lock.
    """

    def __init__(self, wire: FleetWire, tlog: TlogWriter | None, refused_path: Path | None = None,
                 clock_s: Callable[[], float] = time.time) -> None:
        self.wire = wire
        self.tlog = tlog
        self.sequences = SequenceTracker()
        self.bytes: dict[tuple[int, int], int] = defaultdict(int)
        self._refused_path = refused_path
        self._clock_s = clock_s
        self._lock = threading.Lock()
        self._refused_file: Any = None
        self._closed = False
        self.refused_by_reason = dict.fromkeys(REASONS, 0)
        self.refused_recorded = 0

    def verifier(self) -> Callable[[bytes, str], tuple[str, bytes]]:
        """The decode of the launcher's Zenoh bus: ``(key, payload)`` when the key is one the fleet writes and
        the payload passes the signing policy (``FleetWire.verify``); a refused payload is recorded and its
        error raised again, for the bus to count."""
        def verify(raw: bytes, key: str) -> tuple[str, bytes]:
            try:
                return key, self.wire.verify(raw, key)
            except CodecError as exc:
                self.refused(key, raw, refusal_reason(exc), str(exc))
                raise
        return verify

    def take(self, key: str, payload: bytes) -> Any:
        """The message of a payload :meth:`verifier` passed (``FleetWire.decode_verified``), its frames
        recorded; None, the payload recorded as refused, when the decode refuses it."""
        return self.take_all([(key, payload)])[0]

    def take_all(self, payloads: Sequence[tuple[str, bytes]], arrived_unix_s: Sequence[float] | None = None
                 ) -> list[Any]:
        """:meth:`take` of each ``(key, payload)``, oldest first; their accepted frames go into the tlog in
        one write, each stamped with its payload's ``arrived_unix_s`` (default: now, all alike)."""
        accepted: list[tuple[float, bytes]] = []
        messages = []
        now_s = self._clock_s() if arrived_unix_s is None else 0.0
        for i, (key, payload) in enumerate(payloads):
            try:
                messages.append(self.wire.decode_verified(payload, key))
            except CodecError as exc:
                self.refused(key, payload, refusal_reason(exc), str(exc))
                messages.append(None)
                continue
            self._count(payload, now_s if arrived_unix_s is None else arrived_unix_s[i], accepted)
        if self.tlog is not None:
            self.tlog.write_stamped(accepted)
        return messages

    def _count(self, payload: bytes, arrived_unix_s: float, accepted: list[tuple[float, bytes]]) -> None:
        """A payload that passed ``FleetWire.decode``: its frames counted per source (read off their headers:
        the decode checked every frame, none is parsed twice) and added to ``accepted``."""
        for frame in frames_by_length(payload):
            source = (frame[SYSID_OFFSET], frame[COMPID_OFFSET])
            self.sequences.add(*source, frame[SEQUENCE_OFFSET])
            self.bytes[source] += len(frame)
            accepted.append((arrived_unix_s, frame))

    def refused(self, key: str, payload: bytes, reason: str, detail: str) -> None:
        """A payload ``FleetWire.decode`` refused on ``key``: counted under ``reason``, recorded while that
        reason has fewer than :data:`RECORDS_PER_REASON` records."""
        with self._lock:
            self.refused_by_reason[reason] += 1
            if self._closed or self._refused_path is None or self.refused_by_reason[reason] > RECORDS_PER_REASON:
                return
            if self._refused_file is None:
                self._refused_file = self._refused_path.open("a", encoding="utf-8")
            record = {"wall_time_unix_s": round(self._clock_s(), 6), "key": key[:RECORD_KEY_MAX_CHARS],
                      "reason": reason, "detail": detail[:2 * RECORD_KEY_MAX_CHARS], "payload_bytes": len(payload),
                      "payload_hex": payload[:RECORD_PAYLOAD_MAX_BYTES].hex()}
            self._refused_file.write(json.dumps(record) + "\n")
            self._refused_file.flush()
            self.refused_recorded += 1

    def links(self, sim_time_s: float) -> dict[str, dict]:
        """Per source "sysid/compid": frames received, lost, reordered and duplicated (from sequence numbers),
        bytes, bit rate: what the launcher accepted from the wire (the link model acts inside the receivers)."""
        return {f"{s}/{c}": {"received": n.received, "lost": n.lost, "reordered": n.reordered,
                             "duplicates": n.duplicates,
                             "loss_ratio": n.loss_ratio, "bytes": self.bytes[(s, c)],
                             "bps_mean": 8 * self.bytes[(s, c)] / sim_time_s if sim_time_s > 0 else None}
                for (s, c), n in sorted(self.sequences.sources.items())}

    def refused_report(self) -> dict:
        """metrics.json's ``frames_refused``: payloads refused per reason, how many were recorded, and where."""
        with self._lock:
            return {"total": sum(self.refused_by_reason.values()), "by_reason": dict(self.refused_by_reason),
                    "recorded": self.refused_recorded,
                    "file": self._refused_path.name if self.refused_recorded else None,
                    "records_per_reason_max": RECORDS_PER_REASON}

    def close(self) -> None:
        """Close the refused-frames file; what is refused afterwards is only counted."""
        with self._lock:
            self._closed = True
            if self._refused_file is not None:
                self._refused_file.close()
                self._refused_file = None
