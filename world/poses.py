"""What each robot puts on its pose key, as the world sees it on its router: a robot
whose host withholds its pose, or floods it, is lost for it, with the cause, and its
neighbours are not (they stop waiting for a silent neighbour: zswarm.agents.clock).

The world counts the samples on every ``pose/<id>`` without decoding them: each robot's
key has a ring channel of its own, which Zenoh fills without Python (a callback per pose
took the GIL from the world's main thread N times a tick: at N = 30 the world's CPU was
6.0 ms a tick against 4.1 in rings, three alternating pairs) and the main thread drains (``drain``: before a
tick's step, and each time ``flooding`` or ``check`` reads the counts). A flood overwrites
its own ring only; a ring holds RING_POSES, over the flood bound, so a flood still counts
past it between two drains. After each tick, ``check``: a live robot that has
answered the last WITHHELD_S of ticks without one pose is ``withheld-poses``; one whose key
carried more than FLOOD_PER_TICK poses a tick over FLOOD_TICKS ticks is ``pose-flood``. A
healthy robot puts exactly one pose a tick, before its command."""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from zswarm.protocol.keys import Keys
from zswarm.protocol.messages import Pose, ProtocolError

WITHHELD_S = 2.0          # simulated seconds of answered ticks without a pose
FLOOD_PER_TICK = 8
FLOOD_TICKS = 3
RING_POSES = 64           # per robot's key, over FLOOD_PER_TICK x FLOOD_TICKS
FLOOD_DRAIN_S = 0.05      # while a tick waits, the rings are read at most this often


class PoseWatch:
    def __init__(self, keys: Keys, ids: list[int], dt_s: float, *, liars: frozenset[int] = frozenset(),
                 on_claim: Callable[[int, int, float, float], None] | None = None) -> None:
        """``on_claim(robot, tick, x_m, y_m)``: the poses of ``liars`` decoded and handed on
        (a run's ``[[attacks]]``: zswarm.world.lies); every other pose is only counted."""
        self.keys = keys
        self.liars = liars if on_claim is not None else frozenset()
        self.on_claim = on_claim
        self.rings: list[tuple[int, Any]] = []      # (robot, its pose key's ring channel)
        self.count = dict.fromkeys(ids, 0)          # poses since the last check
        self.quiet_ticks = dict.fromkeys(ids, 0)    # ticks in a row without one
        self.flood_ticks = dict.fromkeys(ids, 0)    # ticks in a row over the bound
        self.withheld_after = max(20, math.ceil(WITHHELD_S / dt_s))
        self.drained_at = 0.0                       # time.monotonic() of the last drain

    def subscribe(self, session: Any) -> list[Any]:
        import zenoh
        subs = [session.declare_subscriber(self.keys.pose(rid), zenoh.handlers.RingChannel(RING_POSES))
                for rid in self.count]
        self.rings = list(zip(self.count, subs, strict=True))
        return subs

    def drain(self) -> None:
        """Count what each ring holds (on the world's main thread), the liars' poses decoded."""
        self.drained_at = time.monotonic()
        count, liars = self.count, self.liars
        for rid, ring in self.rings:
            n = 0
            sample = ring.try_recv()
            while sample is not None:
                n += 1
                if rid in liars:
                    self.claim(rid, sample)
                sample = ring.try_recv()
            if n:
                count[rid] += n

    def claim(self, rid: int, sample: Any) -> None:
        assert self.on_claim is not None
        try:
            pose = self.keys.decode_robot_message(sample.payload.to_bytes(), Pose, key=str(sample.key_expr))
        except ProtocolError:
            return                         # the robots reject it too, and count it
        self.on_claim(rid, pose.tick, pose.kin.x_m, pose.kin.y_m)

    def flooding(self, live: set[int]) -> list[tuple[int, str, str]]:
        """While a tick waits for commands: (robot, cause, why) of each live robot whose key
        has carried over ``FLOOD_TICKS`` ticks' worth of the bound since the last check (a
        flooder that starves its own commands would otherwise hold every robot for the
        liveness timeout; a healthy robot puts at most a few a tick, also after a stop)."""
        bound = FLOOD_PER_TICK * FLOOD_TICKS
        now = time.monotonic()
        if now - self.drained_at < FLOOD_DRAIN_S:
            return []                # a tick that waits this little is no one's flood yet
        self.drain()
        over = [(rid, n) for rid, n in self.count.items() if n > bound and rid in live]
        return [(rid, "pose-flood", f"its pose key carried {n} poses while one tick waited, over "
                                    f"{bound}") for rid, n in over]

    def check(self, live: set[int], answered: set[int]) -> list[tuple[int, str, str]]:
        """After a tick: (robot, cause, why) of each live robot to lose. ``answered``: the
        robots whose command this tick used (a robot that sends nothing is the liveness
        timeout's, not this)."""
        self.drain()
        counts, self.count = self.count, dict.fromkeys(self.count, 0)
        out = []
        for rid, n in counts.items():
            if rid not in live:
                continue
            self.quiet_ticks[rid] = self.quiet_ticks[rid] + 1 if n == 0 and rid in answered else 0
            self.flood_ticks[rid] = self.flood_ticks[rid] + 1 if n > FLOOD_PER_TICK else 0
            if self.quiet_ticks[rid] >= self.withheld_after:
                out.append((rid, "withheld-poses", f"it answered {self.quiet_ticks[rid]} states in a row "
                                                   "without putting its pose"))
            elif self.flood_ticks[rid] >= FLOOD_TICKS:
                out.append((rid, "pose-flood", f"its pose key carried {n} poses in a tick, over "
                                               f"{FLOOD_PER_TICK} for {FLOOD_TICKS} ticks in a row"))
        return out
