"""The run's event log: each event kept for the summary and, as it comes, sent to the
replay, to the ROS 2 bridge and on the run's events key (``zswarm.protocol.keys``)."""
from __future__ import annotations

import logging
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

from zswarm.protocol.messages import Event, encode

if TYPE_CHECKING:
    from zswarm.world.core import WorldCore
    from zswarm.world.recorder import Recorder
    from zswarm.world.ros2 import Ros2Bridge

log = logging.getLogger("zswarm.world")


class EventLog:
    """Events as dicts (``kind``, ``t_s``, ``tick``, ``robots``, ``obstacle``, ``text``);
    ``publisher`` (a zenoh Publisher) and ``ros2`` are set once the shell has made them."""

    def __init__(self, core: WorldCore, recorder: Recorder | None) -> None:
        self.core, self.recorder = core, recorder
        self.events: list[dict[str, Any]] = []
        self.ros2: Ros2Bridge | None = None
        self.publisher: Any = None

    def add(self, kind: str, robots: Iterable[int], text: str, obstacle: int | None = None,
            quiet: bool = False, at: tuple[int, float] | None = None) -> None:
        """An event, at the current tick unless ``at`` (tick, t_s); ``quiet``: not logged."""
        tick, t_s = at or (self.core.tick, self.core.t_s)
        who = list(robots)
        ev: dict[str, Any] = {"kind": kind, "t_s": t_s, "tick": tick,
                              "robots": who, "obstacle": obstacle, "text": text}
        self.events.append(ev)
        if self.recorder:
            self.recorder.log_event(ev)
        if self.ros2 is not None:
            self.ros2.event(ev)
        if not quiet:
            log.info("t=%.2fs %s: %s", t_s, kind, text)
        if self.publisher is not None:
            self.publisher.put(encode(Event(
                kind=kind, tick=tick, t_s=t_s, robots=tuple(who),
                obstacle=-1 if obstacle is None else obstacle, text=text[:1000])))
