"""Independent (Bernoulli) loss: each pose lost with probability ``loss``."""
from __future__ import annotations

from typing import TYPE_CHECKING

from zswarm.protocol.links.draws import STREAM_LOSS, uniform
from zswarm.protocol.schema import F, unit_interval

if TYPE_CHECKING:
    from zswarm.protocol.links.faults import Link

CAUSE = "loss"            # its drops in the link ledger (drop_fault_loss)
KEYS = (("loss", F("float", 0.0, unit_interval)),)
MEANINGS = {"loss": "independent (Bernoulli) loss probability of each pose"}


def active(link: Link) -> bool:
    return bool(link.params.loss)


def loses(link: Link, seq: int) -> bool:
    return uniform(link.seed, link.src, link.dst, seq, STREAM_LOSS) < float(link.params.loss)
