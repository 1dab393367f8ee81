"""Link-fault emulation on the robot-to-robot pose broadcasts, applied where a pose is
received, per directed link j -> i. No kernel netem here: faults are emulated in the
application.

Every decision is a pure function of (seed, link, sequence number) -- the sequence number
of a pose is the tick it was taken at -- never of thread timing or wall time, so lockstep
runs reproduce exactly (``draws.py``). Each fault is a module of zswarm.protocol.links,
found by what it declares (its keys, meanings, ``active`` and decisions; the package's
docstring): ``delay`` (``delay_ms``, ``jitter_ms``, ``reorder``), ``loss``, ``burst``
(Gilbert-Elliott), ``duplicate``, ``noise`` and ``partition`` (``[[network.partitions]]``).
A lost pose is put down to the first module, in ``FAULTS`` order, that loses it, and
counted under that module's cause (``CAUSES``; the robots' reports carry the counts,
links.csv has ``drop_fault_<cause>``).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from types import ModuleType
from typing import TYPE_CHECKING, Any

from zswarm.protocol import links
from zswarm.protocol.links.draws import HISTORY_TICKS as HISTORY_TICKS  # re-exported
from zswarm.protocol.links.draws import History
from zswarm.protocol.links.draws import uniform as uniform  # re-exported
from zswarm.protocol.schema import F

if TYPE_CHECKING:
    from zswarm.protocol.config import LinkFaults, Partition, RobotConfig

# ours first, in the order their keys are listed; any other fault of the package follows, by name
OURS = ("delay", "loss", "burst", "duplicate", "noise", "partition")
FAULTS = links.found("fault", OURS)
LINK_KEYS = tuple(name for m in FAULTS for name, _ in m.KEYS)


def cause_of(m: ModuleType) -> str:
    """The ledger cause of a fault module that loses poses: its ``CAUSE``, or its name."""
    return str(getattr(m, "CAUSE", links.name_of(m)))


# why a pose was lost, as a robot counts it: the world's channel lost it (or has not
# decided it), it is older than the link's history (a replayed pose), or a fault lost it
CAUSES = tuple(dict.fromkeys(("channel", "too_old",
                              *(cause_of(m) for m in FAULTS if hasattr(m, "loses")))))
KEPT = 0                        # ``Link.lost_cause``: kept; else 1 + its index in CAUSES


def schema() -> dict[str, F]:
    """Every fault's link keys with their defaults (the ``[network]`` table's)."""
    return {name: spec for m in FAULTS for name, spec in m.KEYS}


def link_schema() -> dict[str, F]:
    """The same keys as a ``[[network.links]]`` entry takes them: unset by default."""
    return {name: F(spec.kind, None, spec.check) for name, spec in schema().items()}


def meanings() -> dict[str, str]:
    return {k: v for m in FAULTS for k, v in m.MEANINGS.items()}


@dataclass
class Link:
    """Fault decisions of one directed link src -> dst."""
    seed: int
    src: int
    dst: int
    params: LinkFaults
    dt_s: float
    partitions: tuple[Partition, ...] = ()
    state: dict[str, Any] = field(default_factory=dict)     # a fault's own, by its name
    _usable: History[int] = field(default_factory=History)
    _fifo_floor: int = 0
    _lost: dict[int, int] = field(default_factory=dict)        # {seq: lost_cause}

    faulty: bool = False            # any fault on this link (set from params: read every pose)
    # a channel's decisions (network.model other than "links"): {seq: (extra ticks, delay
    # ms) or None for lost}, told by the world; None: no channel
    radio: dict[int, tuple[int, float] | None] | None = None

    def __post_init__(self) -> None:
        on = [m for m in FAULTS if m.active(self)]
        # (cause code, decision) of each losing fault on, in FAULTS order
        self._loses: list[tuple[int, Callable[[Link, int], bool]]] = [
            (1 + CAUSES.index(cause_of(m), 2), m.loses) for m in on if hasattr(m, "loses")]
        self._delays: list[Callable[[Link, int], float]] = [
            m.delay_ms for m in on if hasattr(m, "delay_ms")]
        self._duplicates: list[Callable[[Link, int], bool]] = [
            m.duplicates for m in on if hasattr(m, "duplicates")]
        self._noises: list[Callable[[Link, int], tuple[float, float, float]]] = [
            m.noise for m in on if hasattr(m, "noise")]
        self.faulty = bool(on) or self.radio is not None

    RADIO_KEPT = 4096          # decisions kept per link

    def decided(self, seq: int) -> bool:
        """Whether the channel has decided the pose of tick seq (always, without one)."""
        return self.radio is None or seq in self.radio

    def radio_decide(self, seq: int, extra_ticks: int | None, delay_ms: float) -> None:
        """The channel's decision on the pose of tick seq: usable ``extra_ticks`` after the
        tick after it, and ``delay_ms`` after it was queued; None: lost."""
        radio = self.radio
        if radio is None:
            return
        radio[seq] = None if extra_ticks is None else (extra_ticks, delay_ms)
        if len(radio) > 2 * self.RADIO_KEPT:
            for old in sorted(radio)[:self.RADIO_KEPT]:
                del radio[old]

    def radio_extra_ticks(self, seq: int) -> int:
        got = self.radio.get(seq) if self.radio is not None else None
        return got[0] if got else 0

    def radio_delay_ms(self, seq: int) -> float:
        got = self.radio.get(seq) if self.radio is not None else None
        return got[1] if got else 0.0

    LOST_CACHE = 4096          # decisions kept (a pure function of seq: kept, not recomputed)

    def lost(self, seq: int) -> bool:
        """Whether the pose of tick seq is lost (``lost_cause`` is not ``KEPT``)."""
        return self.lost_cause(seq) != KEPT

    def lost_cause(self, seq: int) -> int:
        """Why the pose of tick seq is lost: ``KEPT`` (0), else 1 + the index of its cause
        in ``CAUSES``. Asked several times for each pose (as it arrives, for the FIFO floor,
        and each tick for the pose the robot must hold), so the newest decisions are kept
        (drawn each time, they took 46 % of a lossy robot's Python time). With a channel, a
        pose it has not decided (or lost) counts as lost by the channel."""
        if seq < 0:
            return KEPT
        if self.radio is not None and self.radio.get(seq) is None:
            return 1                                    # CAUSES[0]: the channel
        cache = self._lost
        hit = cache.get(seq)
        if hit is None:
            hit = cache[seq] = self._decide_lost(seq)
            if len(cache) > self.LOST_CACHE:
                del cache[next(iter(cache))]
        return hit

    def _decide_lost(self, seq: int) -> int:
        if seq < self._usable.start:
            return 2             # CAUSES[1]: older than the link's history (a replayed pose)
        for cause, loses in self._loses:
            if loses(self, seq):
                return cause
        return KEPT

    def delay_ms(self, seq: int) -> float:
        """The emulated delay of the pose of tick seq (0.0 with no delaying fault)."""
        delays = self._delays
        if len(delays) == 1:
            return delays[0](self, seq)
        total = 0.0
        for delay in delays:
            total += delay(self, seq)
        return total

    def delay_ticks(self, seq: int) -> int:
        """Emulated delay rounded up to whole ticks, plus the channel's extra ticks."""
        ms = self.delay_ms(seq)
        ticks = 0 if ms <= 0 else int(math.ceil(ms / (self.dt_s * 1000.0) - 1e-9))
        return self.radio_extra_ticks(seq) + ticks

    def usable_from(self, seq: int) -> int:
        """The first tick at which the pose of tick seq may be used (when it is not lost).
        FIFO: never before the last pose sent before it that was not lost."""
        if seq < 0:
            return 0
        usable = self._usable
        if seq < usable.start:                   # older than the history (a replayed pose)
            return seq + 1 + self.delay_ticks(seq)
        while usable.end <= seq:                 # filled in order: no recursion
            t = usable.end
            own = t + 1 + self.delay_ticks(t)
            if not self.params.reorder:
                own = max(own, self._fifo_floor)
                if not self.lost(t):
                    self._fifo_floor = own
            usable.append(own)
        return usable[seq]

    def duplicated(self, seq: int) -> bool:
        for dup in self._duplicates:
            if dup(self, seq):
                return True
        return False

    def noise(self, seq: int) -> tuple[float, float, float]:
        """Noise (dx, dy, dtheta) on the pose of tick seq, summed over the noisy faults."""
        noises = self._noises
        if len(noises) == 1:
            return noises[0](self, seq)
        dx = dy = dth = 0.0
        for noise in noises:
            ex, ey, eth = noise(self, seq)
            dx, dy, dth = dx + ex, dy + ey, dth + eth
        return dx, dy, dth

    def expected_tick(self, tick: int, horizon: int | None = None) -> int:
        """The newest pose tick the receiver must hold to decide ``tick`` (lockstep): the
        largest seq <= tick - 1 not lost and usable by ``tick``, looked for over the last
        ``horizon`` ticks (default: half the link's history); -1 when there is none (then
        the pose it holds, or the scenario start, stands in)."""
        horizon = HISTORY_TICKS // 2 if horizon is None else horizon
        seq = tick - 1
        stop = max(-1, tick - 1 - horizon)
        while seq > stop:
            if not self.lost(seq) and self.usable_from(seq) <= tick:
                return seq
            seq -= 1
        return -1


def links_into(config: RobotConfig) -> dict[int, Link]:
    """The incoming links of a robot from each robot it watches (with the channel's
    decisions when ``network.model`` is a channel)."""
    channel = config.network_model != "links"
    return {src: Link(config.seed, src, config.robot_id, faults, config.dt_s, config.partitions,
                      radio={} if channel else None)
            for src, faults in config.link_faults.items()}
