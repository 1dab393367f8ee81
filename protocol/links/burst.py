"""Gilbert-Elliott burst loss when ``ge_p`` > 0: a good/bad Markov chain over the sequence
numbers (good -> bad with probability ``ge_p``, bad -> good with ``ge_r``), losing a pose
with ``ge_loss_good`` / ``ge_loss_bad``. Long-run loss rate
``(r * loss_good + p * loss_bad) / (p + r)``; mean bad-burst length 1 / r. The chain is the
link's sequential state (``Link.state["burst"]``), bounded as the link's history is."""
from __future__ import annotations

from typing import TYPE_CHECKING

from zswarm.protocol.links.draws import STREAM_GE, STREAM_LOSS, History, uniform
from zswarm.protocol.schema import F, unit_interval

if TYPE_CHECKING:
    from zswarm.protocol.links.faults import Link

CAUSE = "burst"            # its drops in the link ledger (drop_fault_burst)
KEYS = (("ge_p", F("float", 0.0, unit_interval)),
        ("ge_r", F("float", 1.0, unit_interval)),
        ("ge_loss_good", F("float", 0.0, unit_interval)),
        ("ge_loss_bad", F("float", 1.0, unit_interval)))
MEANINGS = {
    "ge_p": "Gilbert-Elliott burst loss: probability good -> bad per pose (0: off)",
    "ge_r": "Gilbert-Elliott: probability bad -> good per pose (mean burst 1 / ge_r)",
    "ge_loss_good": "Gilbert-Elliott: loss probability in the good state",
    "ge_loss_bad": "Gilbert-Elliott: loss probability in the bad state",
}


def active(link: Link) -> bool:
    return float(link.params.ge_p) > 0


def chain(link: Link) -> History[bool]:
    """The link's good/bad chain (True: bad), filled in sequence order."""
    got: History[bool] | None = link.state.get("burst")
    if got is None:
        got = link.state["burst"] = History()
    return got


def bad_state(link: Link, seq: int) -> bool:
    """The chain's state for sequence number seq (it starts good at 0)."""
    p, r = link.params.ge_p, link.params.ge_r
    bad = chain(link)
    while bad.end <= seq:
        prev = bad.last(False)
        u = uniform(link.seed, link.src, link.dst, bad.end, STREAM_GE)
        bad.append((u >= r) if prev else (u < p))
    return bad[seq]


def loses(link: Link, seq: int) -> bool:
    if seq < chain(link).start:
        return True              # older than the chain's history: only a replayed pose
    p = link.params
    rate = float(p.ge_loss_bad if bad_state(link, seq) else p.ge_loss_good)
    # a separate draw for the loss itself; rate 1 or 0 needs no draw
    return rate >= 1.0 or (rate > 0 and
                           uniform(link.seed, link.src, link.dst, seq, STREAM_LOSS + 16) < rate)
