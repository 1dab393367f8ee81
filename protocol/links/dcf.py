"""The embedded radio's channel (zswarm.protocol.links.radio): 802.11 broadcast DCF on a
shared medium, with path loss, fading and SINR reception, as a pure function of (seed,
positions, traffic). Its model, keys and defaults are radio.py's docstring; this module
is the event loop."""
from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from zswarm.protocol.links.radio import RadioParams

LIGHT_MPS = 299_792_458.0

CAUSE_CODES = {0: "", 1: "signal", 2: "collision", 3: "queue"}
DELIVERED, SIGNAL, COLLISION, QUEUE = 0, 1, 2, 3


class Decided(NamedTuple):
    """What became of robot row ``src``'s pose of tick ``seq`` at every row: ``delay_s``
    from when it was offered (joined its sender's queue) where delivered (NaN where not,
    and at ``src``), ``cause`` a code of CAUSE_CODES (DELIVERED where delivered)."""
    src: int
    seq: int
    delay_s: np.ndarray
    cause: np.ndarray


class _Tx:
    __slots__ = ("src", "seq", "size", "ready_s", "start_s", "end_s", "power_mw", "u", "alone", "overlaps",
                 "locked", "decided")

    def __init__(self, src: int, seq: int, size: int, ready_s: float, start_s: float, end_s: float,
                 power_mw: list[float], u: list[float], alone: list[bool]) -> None:
        self.src, self.seq, self.size, self.ready_s = src, seq, size, ready_s
        self.start_s, self.end_s, self.power_mw, self.u, self.alone = start_s, end_s, power_mw, u, alone
        self.overlaps: list[_Tx] = []
        self.locked = [False] * len(power_mw)   # the receivers that lock onto it
        self.decided: Decided | None = None


Queued = tuple[int, float, int, int, int, list[float], list[float], list[bool]]


class RadioChannel:
    """The channel of one run: ``offer`` a tick's frames with the robots' positions, then
    ``advance`` to the tick's end for the frames decided in it (each once; a frame still
    queued or on the air is decided in a later tick; each sender's come in seq order).

    Channel access is 802.11's DCF as each robot hears the medium: a backoff counter of
    slots that counts down while the medium has been idle for DIFS (EIFS after a frame
    the robot failed to decode) and freezes while it is busy; a new counter after each of
    the robot's own frames (post-backoff) and for a frame that finds the medium busy.
    The draws of a tick are numpy's (vectorised); the event loop works on plain floats
    (per frame it touches each robot a few times, where numpy's per-call cost on arrays
    of N would dominate).

    Deterministic: one generator seeded by the run's seed draws everything, in an order
    fixed by the ticks, the positions and which robots are live."""

    def __init__(self, params: RadioParams, n: int, *, seed: int, dt_s: float) -> None:
        self.p, self.n, self.seed, self.dt_s = params, n, seed, dt_s
        self.rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(
            [seed & (2**63 - 1), 0x7AD10])))
        # per sender: (seq, ready_s, size, backoff if it finds the medium busy, post-backoff
        # after it, received power at every row, draws, received if alone at every row)
        self.queues: list[deque[Queued]] = [deque() for _ in range(n)]
        self.next_start = [math.inf] * n        # when each sender's head frame goes on the air
        self.arrives = [math.inf] * n           # ... or when it joins an empty queue
        self.slots = [0] * n                    # each robot's backoff counter
        self.since = [0.0] * n                  # ... counting down from this time
        self.busy_until = [0.0] * n             # the medium as each robot hears it
        self.locked_until = [-1.0] * n          # each receiver decodes one frame at a time
        self.on_air: list[_Tx] = []
        self.shadow = np.zeros((n, n))
        self.dist = np.zeros((n, n))
        self.tick = -1
        self.noise_mw = 10.0 ** (params.noise_dbm / 10.0)
        self.sense_mw = 10.0 ** (params.sensitivity_dbm / 10.0)
        self.preamble_ratio = 10.0 ** (params.preamble_snr_db / 10.0)
        self.sense_cs_mw = 10.0 ** (params.carrier_sense_dbm / 10.0)
        self.ed_mw = 10.0 ** (params.energy_detect_dbm / 10.0)
        self.slot_s, self.difs_s = params.slot_us * 1e-6, params.difs_us * 1e-6
        self._held: list[list[Decided]] = [[] for _ in range(n)]

    def offer(self, tick: int, xy: np.ndarray, sizes: list[int], live: np.ndarray) -> list[Decided]:
        """The poses of ``tick`` (``sizes[k]`` bytes from row k; rows not ``live`` send
        nothing) at positions ``xy`` (rows x 2). Returns the frames lost to a full queue
        that are due (see ``advance``)."""
        p, n, rng = self.p, self.n, self.rng
        self.tick = tick
        d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
        self.dist = d
        if p.shadowing_db > 0:
            z = np.triu(rng.standard_normal((n, n)), 1)
            rho = math.exp(-self.dt_s / p.shadowing_corr_s) if tick > 0 else 0.0
            self.shadow = rho * self.shadow + math.sqrt(1.0 - rho * rho) * p.shadowing_db * (z + z.T)
        loss = p.reference_loss_db + 10.0 * p.path_loss_exponent * np.log10(np.maximum(d, 1.0))
        mean_dbm = p.tx_power_dbm - loss - self.shadow
        np.fill_diagonal(mean_dbm, -np.inf)
        mean_mw = 10.0 ** (mean_dbm / 10.0)
        if p.fading != "none":
            m = 1.0 if p.fading == "rayleigh" else p.nakagami_m
            power = mean_mw * rng.gamma(m, 1.0 / m, (n, n))
        else:
            power = mean_mw
        draws = rng.random((n, n))
        # received alone (no other frame on the air), per frame and receiver: for the rest,
        # _finish adds the frames that overlapped it
        bits = 8.0 * (np.asarray(sizes, dtype=float)[:, None] + p.overhead_bytes)
        alone = ((power >= self.sense_mw) & (power >= self.preamble_ratio * self.noise_mw)
                 & (draws >= _per_all(power / self.noise_mw, bits, p.bandwidth_mhz / p.rate_mbps))).tolist()
        rows, us = power.tolist(), draws.tolist()
        backoff = rng.integers(0, p.cw_slots + 1, (2, n)).tolist()
        t0 = (tick * self.dt_s + rng.random(n) * (p.offer_spread_ms * 1e-3)).tolist()
        dropped: list[Decided] = []
        for s in np.flatnonzero(live).tolist():
            q = self.queues[s]
            if len(q) >= p.queue_frames:
                cause = np.full(n, QUEUE, dtype=np.int8)
                self._held[s].append(Decided(src=s, seq=tick, delay_s=np.full(n, np.nan), cause=cause))
                dropped += self._release(s)
                continue
            q.append((tick, t0[s], sizes[s], backoff[0][s], backoff[1][s], rows[s], us[s], alone[s]))
            if len(q) == 1:
                self.arrives[s] = t0[s]
        return dropped

    def _arm(self, s: int, ready_s: float) -> None:
        """Sender s has a frame at its queue's head from ``ready_s``: when it starts. On an
        idle medium it goes after DIFS once any post-backoff has run out; on a busy one it
        counts down a backoff (its post-backoff's rest, else a new one) once the medium is
        idle again."""
        slot = self.slot_s
        if self.busy_until[s] <= ready_s:
            if not (self.slots[s] and self.since[s] + self.slots[s] * slot > ready_s):
                self.slots[s] = 0
                self.since[s] = max(self.since[s], ready_s + self.difs_s)
        elif not self.slots[s]:
            self.slots[s] = self.queues[s][0][3]
        self.next_start[s] = self.since[s] + self.slots[s] * slot

    def _defer(self, tx: _Tx, sensed_s: float) -> None:
        """The robots that hear ``tx`` (locked onto it above ``carrier_sense_dbm``, or any
        frame above ``energy_detect_dbm``), but those whose own start is within the CCA
        delay (not yet sensed): their counters freeze (the whole slots counted stay
        counted) and count on DIFS after it."""
        start, end = tx.start_s, tx.end_s
        slot, after = self.slot_s, tx.end_s + self.difs_s
        slots, since, busy, nxt = self.slots, self.since, self.busy_until, self.next_start
        cs, ed, locked = self.sense_cs_mw, self.ed_mw, tx.locked
        for r, pw in enumerate(tx.power_mw):
            if not (pw >= ed or (locked[r] and pw >= cs)) or r == tx.src:
                continue
            if start <= nxt[r] < start + sensed_s:
                continue
            if slots[r] and since[r] < start:
                slots[r] = max(0, slots[r] - int((start - since[r]) / slot + 1e-9))
            if busy[r] < end:
                busy[r] = end
            if since[r] < after:
                since[r] = after
            if nxt[r] < math.inf:
                nxt[r] = since[r] + slots[r] * slot

    def advance(self) -> list[Decided]:
        """Run the channel to the end of the tick offered last: the frames decided in it."""
        p = self.p
        end_s = (self.tick + 1) * self.dt_s
        sensed = p.cca_delay_us * 1e-6
        nxt, arrives = self.next_start, self.arrives
        airing = list(self.on_air)
        done: list[_Tx] = []
        while True:
            start, come = min(nxt), min(arrives)
            upto = min(start, come, end_s)
            ended = sorted((tx for tx in airing if tx.end_s <= upto), key=lambda t: t.end_s)
            if ended:                             # decided: who failed waits EIFS after it
                for tx in ended:
                    self._finish(tx)
                    airing.remove(tx)
                    done.append(tx)
                continue
            if upto >= end_s:
                break
            if come <= start:                     # a frame joins its empty queue: armed now
                c = arrives.index(come)
                arrives[c] = math.inf
                self._arm(c, come)
                continue
            s = nxt.index(start)
            seq, ready, size, _, post, power, u, alone = self.queues[s].popleft()
            tx = _Tx(s, seq, size, ready, start, start + p.airtime_s(size), power, u, alone)
            for other in airing:
                other.overlaps.append(tx)
                tx.overlaps.append(other)
            self._lock(tx, airing)
            airing.append(tx)
            self._defer(tx, sensed)
            self.busy_until[s] = max(self.busy_until[s], tx.end_s)
            self.slots[s] = post
            self.since[s] = tx.end_s + self.difs_s
            nxt[s] = math.inf
            if self.queues[s]:
                self._arm(s, tx.end_s)
        self.on_air = airing
        for tx in done:
            assert tx.decided is not None
            self._held[tx.src].append(tx.decided)
        out: list[Decided] = []
        for s in sorted({tx.src for tx in done}):
            out += self._release(s)
        return out

    def _lock(self, tx: _Tx, airing: list[_Tx]) -> None:
        """The receivers that lock onto ``tx`` as it starts: not sending, not locked onto
        another frame, the frame above ``sensitivity_dbm`` and its SINR then (the frames
        on the air) at least ``preamble_snr_db``. A receiver decodes one frame at a time;
        a frame it does not lock onto is lost to it. As ns-3's preamble detection: frames
        that start within ``cca_delay_us`` of each other compete at each receiver, the
        strongest is kept if its SINR passes, else none; a robot that starts sending drops
        the frame it was locked onto."""
        n, start, pw = self.n, tx.start_s, tx.power_mw
        floor = [self.noise_mw] * n               # noise and the frames on the air
        sending = {tx.src}
        for o in airing:
            sending.add(o.src)
            op = o.power_mw
            for r in range(n):
                floor[r] += op[r]
            if o.locked[tx.src]:
                o.locked[tx.src] = False
                self.locked_until[tx.src] = -1.0
        need, sense, until = self.preamble_ratio, self.sense_mw, self.locked_until
        lock = tx.locked
        for r in range(n):
            lock[r] = (until[r] < start and r not in sending and pw[r] >= sense
                       and pw[r] >= need * floor[r])
        window = self.p.cca_delay_us * 1e-6
        for o in airing:
            if o.start_s + window <= start:
                continue
            held, op = o.locked, o.power_mw
            for r in range(n):
                if not held[r]:
                    continue
                if pw[r] > op[r]:                  # the newer is stronger: it, if it passes
                    held[r] = False
                    lock[r] = pw[r] >= sense and pw[r] >= need * floor[r]
                    if not lock[r]:
                        until[r] = -1.0
                elif op[r] < need * (floor[r] - op[r] + pw[r]):
                    held[r] = False                # the older, with the newer on: fails
                    until[r] = -1.0
        end = tx.end_s
        for r in range(n):
            if lock[r]:
                until[r] = end

    def _finish(self, tx: _Tx) -> None:
        """``tx`` has ended: decided at every row (detected, the receiver not on the air
        during it, and its draw above the error rate at its SINR: else cause SIGNAL when
        it would fail alone, COLLISION when only because of the frames overlapping it).
        A receiver that locked onto it and failed waits EIFS after it."""
        p, n = self.p, self.n
        alone, locked = tx.alone, tx.locked
        if tx.overlaps:
            floor = [self.noise_mw] * n
            clear = list(locked)
            for o in tx.overlaps:
                op = o.power_mw
                for r in range(n):
                    floor[r] += op[r]
                clear[o.src] = False              # on the air during it: not receiving
            bits = 8.0 * (tx.size + p.overhead_bytes)
            gain = p.bandwidth_mhz / p.rate_mbps
            pw, u = tx.power_mw, tx.u
            ok = [alone[r] and clear[r] and u[r] >= _per(pw[r] / floor[r], bits, gain) for r in range(n)]
        else:
            ok = [a and b for a, b in zip(alone, locked, strict=True)]
        cause = [DELIVERED if k else (COLLISION if a else SIGNAL) for k, a in zip(ok, alone, strict=True)]
        cause[tx.src] = DELIVERED
        flight = tx.end_s - tx.ready_s
        dist = self.dist[tx.src].tolist()
        delay = [flight + dist[r] / LIGHT_MPS if ok[r] else math.nan for r in range(n)]
        tx.decided = Decided(src=tx.src, seq=tx.seq, delay_s=np.array(delay),
                             cause=np.array(cause, dtype=np.int8))
        eifs = tx.end_s + p.eifs_us * 1e-6
        since, nxt, slots, slot = self.since, self.next_start, self.slots, self.slot_s
        for r in range(n):
            if locked[r] and not ok[r] and since[r] < eifs:
                since[r] = eifs
                if nxt[r] < math.inf:
                    nxt[r] = eifs + slots[r] * slot

    def _release(self, s: int) -> list[Decided]:
        """Sender s's held frames older than its oldest still queued or on the air (a
        queue drop waits for the frames ahead of it)."""
        held = self._held[s]
        if not held:
            return []
        queued = self.queues[s]
        floor = min(([queued[0][0]] if queued else []) + [tx.seq for tx in self.on_air if tx.src == s],
                    default=math.inf)
        ready = sorted((d for d in held if d.seq < floor), key=lambda d: d.seq)
        if ready:
            self._held[s] = [d for d in held if d.seq >= floor]
        return ready


def _per(sinr: float, bits: float, gain: float) -> float:
    """A frame's error rate of ``bits`` at ``sinr``: ``1 - (1 - BER)^bits``, with ``BER =
    Q(sqrt(2 SINR B / R))`` (``gain`` = B / R)."""
    ber = min(0.5 * math.erfc(math.sqrt(sinr * gain)), 0.5)
    return -math.expm1(bits * math.log1p(-ber))


def _per_all(sinr: np.ndarray, bits: np.ndarray, gain: float) -> np.ndarray:
    """``_per`` over arrays (a tick's frames at every receiver at once)."""
    from scipy.special import erfc  # here: 0.3 s to import, and every process loads this module
    ber = np.minimum(0.5 * erfc(np.sqrt(sinr * gain)), 0.5)
    out: np.ndarray = -np.expm1(bits * np.log1p(-ber))
    return out
