"""Partitions: ``[[network.partitions]] groups = [[...], [...]], start_s, end_s`` cut every
link between two different groups for poses taken in [start_s, end_s). Its keys are that
table's (zswarm.protocol.scenario), not a link's."""
from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from zswarm.protocol.links.faults import Link

CAUSE = "partition"            # its drops in the link ledger (drop_fault_partition)
KEYS: tuple[tuple[str, object], ...] = ()
MEANINGS: dict[str, str] = {}


def active(link: Link) -> bool:
    return bool(link.partitions)


def loses(link: Link, seq: int) -> bool:
    t_s = seq * link.dt_s
    for part in link.partitions:
        if part.start_s <= t_s < part.end_s:
            a, b = part.side_of(link.src), part.side_of(link.dst)
            if a is not None and b is not None and a != b:
                return True
    return False
