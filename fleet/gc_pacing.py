"""The cyclic garbage collector's pace in the in-memory loop: young collections far rarer than Python's default.

A tick allocates and drops thousands of short-lived containers (every message, its carried copy, the
inboxes). Reference counting frees them, so they are no garbage, but while a tick holds them they count
towards the young generation's threshold (700 by default). The loop of a 200-vessel run of 5 s
collected 464 times, 42 of them the middle generation and once the whole heap (numpy, scipy, numba and
every node): 0.33 s of its 5.1 s of CPU. With :data:`YOUNG_THRESHOLD` it collected once, in 0.001 s
(gc.callbacks over the same loop; Case 1's collected 5 times at the default, in no measurable time).
Cycles, which the loop does not make, are still collected, only later. The fleet's processes are left at
the default: over a lockstep Case 1 run of 10 s a vehicle process collected only while it started, and the
physics spent 0.15 s of its 1.8 s of CPU collecting, 0.13 s with the threshold raised.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

YOUNG_THRESHOLD = 5000  # objects; Python's default is 700


@contextmanager
def young_collections_rarer(threshold: int = YOUNG_THRESHOLD) -> Iterator[None]:
    """Raise the young generation's threshold to at least ``threshold`` for the block, then restore the
    thresholds as they were (the older generations' are kept)."""
    before = gc.get_threshold()
    gc.set_threshold(max(threshold, before[0]), *before[1:])
    try:
        yield
    finally:
        gc.set_threshold(*before)
