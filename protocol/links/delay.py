"""Delay: ``delay_ms`` fixed and ``jitter_ms`` drawn uniformly from [0, jitter_ms] for each
pose; in lockstep both are simulated time, rounded **up** to whole ticks by the link.
``reorder = false`` keeps delivery FIFO (a pose is never usable before the one sent
before it); ``reorder = true`` lets jitter reorder."""
from __future__ import annotations

from typing import TYPE_CHECKING

from zswarm.protocol.links.draws import STREAM_DELAY, uniform
from zswarm.protocol.schema import F, non_negative

if TYPE_CHECKING:
    from zswarm.protocol.links.faults import Link

KEYS = (("delay_ms", F("float", 0.0, non_negative)),
        ("jitter_ms", F("float", 0.0, non_negative)),
        ("reorder", F("bool", False)))
MEANINGS = {
    "delay_ms": "fixed delay of a received pose (lockstep: simulated time, rounded up to whole ticks)",
    "jitter_ms": "extra delay drawn uniformly from [0, jitter_ms] for each pose",
    "reorder": "let jitter reorder poses (false: delivery stays FIFO)",
}


def active(link: Link) -> bool:
    return bool(link.params.delay_ms or link.params.jitter_ms)


def delay_ms(link: Link, seq: int) -> float:
    fixed_ms, jitter_ms = float(link.params.delay_ms), float(link.params.jitter_ms)
    return fixed_ms + (jitter_ms * uniform(link.seed, link.src, link.dst, seq, STREAM_DELAY)
                       if jitter_ms else 0.0)
