"""Duplicates: a pose arrives twice with probability ``duplicate`` (the copy is counted
and ignored: a robot keeps the newest pose of each neighbour)."""
from __future__ import annotations

from typing import TYPE_CHECKING

from zswarm.protocol.links.draws import STREAM_DUP, uniform
from zswarm.protocol.schema import F, unit_interval

if TYPE_CHECKING:
    from zswarm.protocol.links.faults import Link

KEYS = (("duplicate", F("float", 0.0, unit_interval)),)
MEANINGS = {"duplicate": "probability that a pose arrives twice (the copy is counted and ignored)"}


def active(link: Link) -> bool:
    return bool(link.params.duplicate)


def duplicates(link: Link, seq: int) -> bool:
    return uniform(link.seed, link.src, link.dst, seq, STREAM_DUP) < float(link.params.duplicate)
