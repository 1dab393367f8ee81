"""What the world measures of its own run, apart from the physics: CPU over the tick loop
(world and recorder; the robots report theirs), memory (sampled every MEMORY_SAMPLE_TICKS
ticks, the peak of each MEMORY_EVERY_TICKS kept),
and with ``runtime.trace`` the tick's timestamps (zswarm.world.trace). summary.json gets
``cpu``, ``memory`` and ``trace`` from here; they are wall-clock figures, never compared
between runs."""
from __future__ import annotations

import time
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

from zswarm.protocol.config import WorldConfig
from zswarm.protocol.messages import encode
from zswarm.world import procstat
from zswarm.world.recorder import WRITE_EVERY_TICKS
from zswarm.world.trace import TickTrace

if TYPE_CHECKING:
    import zenoh

    from zswarm.protocol.messages import RobotState

# one memory window per write cycle of the recorder (it holds that many ticks, then
# writes them): its RSS rises and falls within the cycle, so each window's peak is the
# envelope a long run needs. RSS is sampled twenty times a window: a sample taken once per
# cycle caught a random phase of it, and a slope fitted to such samples moved by several
# MB per 1000 ticks between equal runs. Two reads of /proc per 100 ticks.
MEMORY_EVERY_TICKS = WRITE_EVERY_TICKS
MEMORY_SAMPLE_TICKS = 100


class Meter:
    def __init__(self, config: WorldConfig) -> None:
        self.trace = TickTrace() if config.runtime.trace else None
        self.recorder_pid: int | None = None
        self.cpu: dict[str, float] = {}
        self._cpu_start: dict[str, float] | None = None
        # {"ticks": [t, ...], "world_rss_mb": [peak over the ticks up to t since the last
        # entry, ...], "recorder_rss_mb": [...]}: one entry per MEMORY_EVERY_TICKS (bounded)
        self.memory: dict[str, list[Any]] = {"ticks": [], "world_rss_mb": [], "recorder_rss_mb": []}
        self._peak = (0.0, 0.0)                  # (world, recorder) since the last entry
        # the steady state: from the end of the first report flush (start-up, imports and
        # the first solves behind), as the plain loop leaves out its warm-up ticks
        self.steady_from = config.runtime.flush_every_ticks
        self._steady: tuple[float, dict[str, float]] | None = None   # (wall, cpu) there
        self._ended: tuple[float, int] | None = None                 # (wall, ticks) at the end

    def _cpu_now(self) -> dict[str, float]:
        return {"world_s": time.process_time(),
                "recorder_s": procstat.cpu_s(self.recorder_pid) if self.recorder_pid else 0.0}

    def loop_started(self) -> None:
        self._cpu_start = self._cpu_now()

    def loop_ended(self, ticks_stepped: int) -> None:
        self._ended = (time.monotonic(), ticks_stepped)
        if self._cpu_start is not None:
            now = self._cpu_now()
            self.cpu = {k: now[k] - self._cpu_start[k] for k in now}
            if not self.memory["ticks"] or self.memory["ticks"][-1] != ticks_stepped:
                self._sample_memory(ticks_stepped, keep=True)

    def stamp(self, tick: int, name: str) -> None:
        if self.trace:
            self.trace.stamp(tick, name, time.monotonic_ns())

    def tick_done(self, tick: int, ticks_stepped: int) -> None:
        if ticks_stepped == self.steady_from:
            self._steady = (time.monotonic(), self._cpu_now())
        if self.trace:
            self.trace.world_tick_done(tick)
        if ticks_stepped % MEMORY_SAMPLE_TICKS == 0:
            self._sample_memory(ticks_stepped)

    def _sample_memory(self, ticks_stepped: int, *, keep: bool = False) -> None:
        """Sample both RSS into the window's peak; at a window's end (or ``keep``) the
        peak becomes the memory series' entry for ``ticks_stepped``."""
        world = procstat.rss_mb()
        recorder = procstat.rss_mb(self.recorder_pid) if self.recorder_pid else 0.0
        self._peak = (max(self._peak[0], world), max(self._peak[1], recorder))
        if keep or ticks_stepped % MEMORY_EVERY_TICKS == 0:
            m = self.memory
            m["ticks"].append(ticks_stepped)
            m["world_rss_mb"].append(self._peak[0])
            m["recorder_rss_mb"].append(self._peak[1])
            self._peak = (0.0, 0.0)

    def publish(self, tick: int, states: Iterable[RobotState], pubs: Mapping[int, zenoh.Publisher]) -> None:
        """Put each state as it comes (``WorldCore.each_state`` builds the next after this
        one is out); traced, with the time of each put."""
        tr = self.trace
        if tr is None:
            for st in states:
                pubs[st.robot_id].put(encode(st))
            return
        tr.stamp(tick, "puts_start", time.monotonic_ns())
        for st in states:
            data = encode(st)
            tr.state_put(tick, st.robot_id, time.monotonic_ns())
            pubs[st.robot_id].put(data)
        tr.stamp(tick, "puts_end", time.monotonic_ns())

    def summary(self, robots_cpu_s: float, ticks: int, n_robots: int) -> dict[str, Any]:
        out: dict[str, Any] = {"memory": self.memory}
        if self.cpu:
            out["cpu"] = {**self.cpu, "robots_s": robots_cpu_s, "ticks": ticks,
                          "ms_per_robot_tick": 1000.0 * (sum(self.cpu.values()) + robots_cpu_s)
                          / max(1, ticks * n_robots)}
        if self.trace:
            out["trace"] = self.trace.summary()
        return out

    def steady(self, robots_cpu_s: float | None, n_robots: int) -> dict[str, Any] | None:
        """Tick time and CPU per robot-tick from ``steady_from`` to the end (None when the
        run ended before it, or a robot's reports do not cover it)."""
        if self._steady is None or self._ended is None or robots_cpu_s is None or self._cpu_start is None:
            return None
        wall0, cpu0 = self._steady
        ticks = self._ended[1] - self.steady_from
        if ticks <= 0:
            return None
        start = self._cpu_start
        own = sum(self.cpu[k] + start[k] - cpu0[k] for k in cpu0)
        return {"from_tick": self.steady_from, "ticks": ticks,
                "tick_ms": 1000.0 * (self._ended[0] - wall0) / ticks,
                "cpu_ms_per_robot_tick": 1000.0 * (own + robots_cpu_s) / (ticks * n_robots)}
