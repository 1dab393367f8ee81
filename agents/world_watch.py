"""A robot's view of its world: not seen yet, seen, away, gone. A part of the robot's shell
with its own state (``zswarm.agents.process``).

The world's liveliness token goes when the world's process ends (its endpoint then refuses
connections) and also when this robot's session to it closed while the world lives on: a
world stopped for longer than its lease (``runtime.world_lease_ms``), or one that resumed
from a stop and closed this robot's session before it read the robot's keep-alives (the
robot's client then opens a new session within milliseconds; zswarm.world.pauses). So the
token's going ends the robot at once only after the run's final state or when the world's
endpoints refuse connections; otherwise the world is *away*, and gone only if it is not back
within ``runtime.world_lease_ms``.
"""
from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence

from zswarm.protocol.session import refuses

log = logging.getLogger("zswarm.robot")


class WorldWatch:
    POLL_S = 0.25            # how often an away world's endpoints are tried

    def __init__(self, endpoints: Sequence[str], hold_s: float, on_gone: Callable[[], None]) -> None:
        self.endpoints = tuple(endpoints)
        self.hold_s = hold_s
        self.on_gone = on_gone
        self.seen = False
        self.gone = False
        self.finished = False            # the run's final state came
        self.away = False
        self.away_times = 0
        self._lock = threading.Lock()

    def token(self, up: bool) -> None:
        """The world's token came (``up``) or went (on a Zenoh thread)."""
        with self._lock:
            if up:
                self.seen = True
                if self.away:
                    log.info("the world is back")
                self.away = False
                return
            if not self.seen or self.gone or self.away:
                return
            if not self.finished:
                self.away = True
                self.away_times += 1
                threading.Thread(target=self._wait, name="world-away", daemon=True).start()
                return
        self._go()

    def _wait(self) -> None:
        """The world is away: gone when its endpoints refuse connections or it has not come
        back within ``hold_s``."""
        log.warning("the world's token went before the run ended; waiting up to %g s for it to "
                    "come back (its endpoint still takes connections)", self.hold_s)
        deadline = time.monotonic() + self.hold_s
        while True:
            with self._lock:
                if not self.away or self.gone:
                    return
            if self.finished or time.monotonic() > deadline or (
                    self.endpoints and all(refuses(ep) for ep in self.endpoints)):
                self._go()
                return
            time.sleep(self.POLL_S)

    def _go(self) -> None:
        with self._lock:
            if self.gone:
                return
            self.gone = True
        self.on_gone()
