"""Link-fault emulation on the robot-to-robot pose broadcasts, applied where a pose is
received, per directed link j -> i. No kernel netem here: faults are emulated in the
application.

Every decision is a pure function of (seed, link, sequence number) — the sequence number
of a pose is the tick it was taken at — never of thread timing or wall time, so lockstep
runs reproduce exactly. Faults (scenario table ``[network]``, per-link overrides in
``[[network.links]]``):

- ``delay_ms`` fixed delay and ``jitter_ms`` extra delay drawn uniformly from
  [0, jitter_ms]; in lockstep both are in simulated time and rounded **up** to whole ticks:
  a pose of tick k with D ticks of delay is usable from tick k + 1 + D. With
  ``reorder = false`` (default) delivery stays FIFO (a pose is never usable before the one
  sent before it); with ``reorder = true`` jitter may reorder.
- ``loss``: independent (Bernoulli) loss.
- Gilbert-Elliott burst loss when ``ge_p`` > 0: a good/bad Markov chain over the sequence
  numbers (good -> bad with probability ``ge_p``, bad -> good with ``ge_r``), losing a pose
  with ``ge_loss_good`` / ``ge_loss_bad``. Long-run loss rate
  ``(r * loss_good + p * loss_bad) / (p + r)``; mean bad-burst length 1 / r.
- ``duplicate``: probability that a pose arrives twice (the copy is counted and ignored:
  a robot keeps the newest pose of each neighbour).
- ``noise_position_m`` / ``noise_heading_rad``: Gaussian noise on the received pose.
- ``[[network.partitions]] groups = [[...], [...]], start_s, end_s``: every link between
  two different groups is cut for poses taken in [start_s, end_s).
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Generic, TypeVar

from zswarm.protocol.config import LINK_KEYS, LinkFaults, Partition, RobotConfig  # noqa: F401 (LINK_KEYS: re-exported)

M64 = (1 << 64) - 1
STREAM_LOSS, STREAM_GE, STREAM_DELAY, STREAM_DUP, STREAM_NOISE = range(1, 6)


def _mix(x: int) -> int:
    """splitmix64's finaliser: a bijective 64-bit mixer."""
    x = (x + 0x9E3779B97F4A7C15) & M64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & M64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & M64
    return x ^ (x >> 31)


def uniform(seed: int, src: int, dst: int, seq: int, stream: int) -> float:
    """A uniform number in [0, 1) that depends only on its arguments."""
    h = _mix(seed & M64)
    for v in (src, dst, seq, stream):
        h = _mix(h ^ (v & M64))
    return (h >> 11) * (1.0 / (1 << 53))


HISTORY_TICKS = 8192      # per link, the newest 8192 to 16384 ticks of its sequential state


V = TypeVar("V")


class History(Generic[V]):
    """A list filled in sequence-number order that keeps only its newest entries: from
    ``2 * HISTORY_TICKS`` entries on, the oldest ``HISTORY_TICKS`` are dropped (a long run's
    link state stays bounded). ``start``: the sequence number of the first entry kept."""

    __slots__ = ("items", "start")

    def __init__(self) -> None:
        self.items: list[V] = []
        self.start = 0

    @property
    def end(self) -> int:
        """The next sequence number to fill."""
        return self.start + len(self.items)

    def last(self, default: V) -> V:
        return self.items[-1] if self.items else default

    def append(self, value: V) -> None:
        self.items.append(value)
        if len(self.items) >= 2 * HISTORY_TICKS:
            del self.items[:HISTORY_TICKS]
            self.start += HISTORY_TICKS

    def __getitem__(self, seq: int) -> V:
        return self.items[seq - self.start]


@dataclass
class Link:
    """Fault decisions of one directed link src -> dst."""
    seed: int
    src: int
    dst: int
    params: LinkFaults
    dt_s: float
    partitions: tuple[Partition, ...] = ()
    _bad: History[bool] = field(default_factory=History)
    _usable: History[int] = field(default_factory=History)
    _fifo_floor: int = 0
    _lost: dict[int, bool] = field(default_factory=dict)

    def _u(self, seq: int, stream: int) -> float:
        return uniform(self.seed, self.src, self.dst, seq, stream)

    faulty: bool = False            # any fault on this link (set from params: read every pose)
    # a channel's decisions (network.model other than "links"): {seq: (extra ticks, delay
    # ms) or None for lost}, told by the world; None: no channel
    radio: dict[int, tuple[int, float] | None] | None = None

    def __post_init__(self) -> None:
        self.faulty = self.params.any or bool(self.partitions) or self.radio is not None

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

    def bad_state(self, seq: int) -> bool:
        """Gilbert-Elliott state for sequence number seq (the chain starts good at 0)."""
        p, r = self.params.ge_p, self.params.ge_r
        bad = self._bad
        while bad.end <= seq:
            prev = bad.last(False)
            u = self._u(bad.end, STREAM_GE)
            bad.append((u >= r) if prev else (u < p))
        return bad[seq]

    def cut(self, seq: int) -> bool:
        t_s = seq * self.dt_s
        for part in self.partitions:
            if part.start_s <= t_s < part.end_s:
                a, b = part.side_of(self.src), part.side_of(self.dst)
                if a is not None and b is not None and a != b:
                    return True
        return False

    LOST_CACHE = 4096          # decisions kept (a pure function of seq: kept, not recomputed)

    def lost(self, seq: int) -> bool:
        """Whether the pose of tick seq is lost. Asked several times for each pose (as it
        arrives, for the FIFO floor, and each tick for the pose the robot must hold), so the
        newest decisions are kept (drawn each time, they took 46 % of a lossy robot's
        Python time). With a channel, a pose it has not decided (or lost) counts as lost."""
        if seq < 0:
            return False
        if self.radio is not None and self.radio.get(seq) is None:
            return True
        cache = self._lost
        hit = cache.get(seq)
        if hit is None:
            hit = cache[seq] = self._decide_lost(seq)
            if len(cache) > self.LOST_CACHE:
                del cache[next(iter(cache))]
        return hit

    def _decide_lost(self, seq: int) -> bool:
        if seq < self._bad.start or seq < self._usable.start:
            return True          # older than the link's history: only a replayed pose
        if self.cut(seq):
            return True
        p = self.params
        if p.loss and self._u(seq, STREAM_LOSS) < p.loss:
            return True
        if p.ge_p > 0:
            rate = p.ge_loss_bad if self.bad_state(seq) else p.ge_loss_good
            # a separate draw for the loss itself; rate 1 or 0 needs no draw
            if rate >= 1.0 or (rate > 0 and self._u(seq, STREAM_LOSS + 16) < rate):
                return True
        return False

    def delay_ms(self, seq: int) -> float:
        p = self.params
        return p.delay_ms + (p.jitter_ms * self._u(seq, STREAM_DELAY) if p.jitter_ms else 0.0)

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
        dup = self.params.duplicate
        return bool(dup) and self._u(seq, STREAM_DUP) < dup

    def noise(self, seq: int) -> tuple[float, float, float]:
        """Gaussian (dx, dy, dtheta) for the pose of tick seq (Box-Muller on seeded draws)."""
        sp, sh = self.params.noise_position_m, self.params.noise_heading_rad
        if not (sp or sh):
            return 0.0, 0.0, 0.0
        out = []
        for k in range(2):
            u1 = max(self._u(seq, STREAM_NOISE + 8 * k), 1e-300)
            u2 = self._u(seq, STREAM_NOISE + 8 * k + 4)
            rad = math.sqrt(-2.0 * math.log(u1))
            out += [rad * math.cos(2 * math.pi * u2), rad * math.sin(2 * math.pi * u2)]
        return sp * out[0], sp * out[1], sh * out[2]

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


def percentile(values: Sequence[float], q: float) -> float | None:
    """The q-th percentile (0..100) by linear interpolation; None for no values."""
    if not values:
        return None
    s = sorted(values)
    pos = (len(s) - 1) * q / 100.0
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(s) - 1)
    return float(s[lo] + (s[hi] - s[lo]) * (pos - lo))


def percentile_of_counts(counts: Mapping[float, int], q: float) -> float | None:
    """``percentile`` of the values a histogram {value: count} stands for: the same number
    the sorted list of those values gives, in memory bounded by the distinct values."""
    n = sum(counts.values())
    if not n:
        return None
    pos = (n - 1) * q / 100.0
    lo = int(math.floor(pos))
    hi = min(lo + 1, n - 1)
    v_lo: float | None = None
    v_hi: float | None = None
    seen = 0
    for value in sorted(counts):
        seen += counts[value]
        if v_lo is None and seen > lo:
            v_lo = value
        if seen > hi:
            v_hi = value
            break
    assert v_lo is not None and v_hi is not None      # seen reaches n > hi
    return float(v_lo + (v_hi - v_lo) * (pos - lo))
