"""Where a tick goes, from timestamps the processes keep when ``runtime.trace`` is on
(CLOCK_MONOTONIC, shared by every process of one host). Pure bookkeeping, no I/O.

The world stamps, per tick, the start and end of its state puts, each robot's put, the
arrival of each command (on the receiving thread), its physics step and its recording;
each robot stamps, in its reports (``Report.trace``, TRACE_COLUMNS per decided tick), when
its main thread had the state, when its law began and ended and when it put its command.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from zswarm.protocol.percentiles import percentile

SEGMENTS = (
    ("world_step", "the world's physics step and checks"),
    ("state_puts", "the world puts every robot's state"),
    ("state_to_robot", "a state's put to the robot's main thread having it"),
    ("robot_before_law", "the robot puts its pose and takes its neighbours' poses"),
    ("law", "the robot's law"),
    ("law_to_command_put", "the law's end to the command's put (report, encode)"),
    ("command_to_world", "a command's put to its arrival at the world"),
    ("world_alone", "the tick's last command in to the next tick's first state put"),
    ("recording", "the world records the tick (trajectory, diagnostics, replay buffer)"),
    ("tick", "the world's tick: its state puts to the end of its step"),
)


class TickTrace:
    def __init__(self) -> None:
        self.world: dict[int, dict[str, Any]] = {}          # tick -> {name: ns}
        self.put_ns: dict[int, dict[int, int]] = {}
        self.cmd_ns: dict[int, dict[int, int]] = {}
        self.values: dict[str, list[float]] = {name: [] for name, _ in SEGMENTS}

    def stamp(self, tick: int, name: str, ns: int) -> None:
        self.world.setdefault(tick, {})[name] = ns

    def state_put(self, tick: int, rid: int, ns: int) -> None:
        self.put_ns.setdefault(tick, {})[rid] = ns

    def command_in(self, tick: int, rid: int, ns: int) -> None:
        self.cmd_ns.setdefault(tick, {}).setdefault(rid, ns)

    def world_tick_done(self, tick: int) -> None:
        w = self.world.get(tick, {})
        pairs = (("world_step", "step_start", "step_end"), ("state_puts", "puts_start", "puts_end"),
                 ("recording", "record_start", "record_end"), ("tick", "puts_start", "step_end"))
        for name, a, b in pairs:
            if a in w and b in w:
                self.values[name].append((w[b] - w[a]) / 1e6)
        # the world alone on the tick's path: every robot waits for its next state meanwhile
        last_in, next_out = self.cmd_ns.get(tick), self.put_ns.get(tick + 1)
        if last_in and next_out:
            self.values["world_alone"].append((min(next_out.values()) - max(last_in.values())) / 1e6)
        self.world.pop(tick - 1, None)          # puts of tick k are stamped at the end of k - 1

    def robot_rows(self, rid: int, rows: np.ndarray) -> None:
        """A robot's trace rows: (tick, state_ns, law_start_ns, law_end_ns, cmd_put_ns)."""
        for tick, got, start, end, put in rows.tolist():
            sent = self.put_ns.get(tick, {}).get(rid)
            if sent is not None:
                self.values["state_to_robot"].append((got - sent) / 1e6)
            self.values["robot_before_law"].append((start - got) / 1e6)
            self.values["law"].append((end - start) / 1e6)
            self.values["law_to_command_put"].append((put - end) / 1e6)
            arrived = self.cmd_ns.get(tick, {}).get(rid)
            if arrived is not None:
                self.values["command_to_world"].append((arrived - put) / 1e6)
            self.put_ns.get(tick, {}).pop(rid, None)
            self.cmd_ns.get(tick, {}).pop(rid, None)

    def summary(self) -> dict[str, Any]:
        """{segment: {"p50_ms", "p99_ms", "n", "what"}}."""
        return {name: {"p50_ms": percentile(self.values[name], 50),
                       "p99_ms": percentile(self.values[name], 99),
                       "n": len(self.values[name]), "what": what} for name, what in SEGMENTS}
