"""What a robot tells the world besides its commands, without I/O: its law's diagnostics
per tick, its incoming links' counters, pose ages and transport latency, and what it
rejected. Sent as one ``Report`` every ``every_ticks`` ticks and once at the end of a run,
so that the command of every tick carries actuation only.

Exact in lockstep: the link counters at tick k count the poses of ticks before k (all of
them have arrived by then: a neighbour puts its pose of tick k-1 before its command, and
the world sends state k only after every command of tick k-1), never "whatever has come
so far"; the pose ages are kept as a histogram of their values, from which the
percentiles are the same numbers a sorted list gives. Memory stays bounded on long runs.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from zswarm.protocol.links.faults import CAUSES
from zswarm.protocol.messages import DIAG_COLUMNS, LINK_SERIES_EVERY, NO_BARRIER, Report
from zswarm.protocol.percentiles import percentile_of_counts

if TYPE_CHECKING:
    from zswarm.agents.laws import Decision

MAX_ROWS = 100        # decided ticks per report (the message's size cap)


class ReportBook:
    def __init__(self, robot_id: int, watch: list[int], *, realtime: bool, every_ticks: int) -> None:
        self.robot_id = robot_id
        self.watch = list(watch)
        self.realtime = realtime
        self.every = max(1, min(int(every_ticks), MAX_ROWS))
        self.next_due = self.every - 1
        self.ticks: list[int] = []
        self.rows: list[tuple[float, ...]] = []
        self.modes: dict[str, int] = {}
        # per link over folded poses: [sent, delivered, dropped, duplicated, delay ms sum,
        # then the dropped by cause, in the order of zswarm.protocol.links.faults.CAUSES]
        self.counts: dict[int, list[float]] = {j: _entry() for j in self.watch}
        self.pending: dict[int, dict[int, list[float]]] = {j: {} for j in self.watch}
        self.ages: dict[int, dict[float, int]] = {j: {} for j in self.watch}
        self.delays: dict[int, dict[float, int]] = {j: {} for j in self.watch}   # delivered poses'
        self.transit: dict[int, dict[float, int]] = {j: {} for j in self.watch}
        self.block: dict[int, list[float]] = {}    # {j: [age sum, n]} of the current series block
        self.series: list[float] = []
        self.trace: list[int] = []            # runtime.trace: TRACE_COLUMNS per tick
        self.filter_rows: list[float] = []    # (code, smallest h) per tick, filter on

    # --- what happened to a pose as it arrived ---------------------------------------
    def received(self, j: int, seq: int, *, delivered: bool, duplicated: bool,
                 delay_ms: float = 0.0, cause: int = 0) -> None:
        """A pose from j of tick ``seq`` came: delivered, or lost (``cause``: the link's
        ``lost_cause``, 1 + its index in CAUSES)."""
        entry = self.pending[j].get(seq)
        if entry is None:
            entry = self.pending[j][seq] = _entry()
        entry[0] += 1
        entry[1 if delivered else 2] += 1
        if cause:
            entry[4 + cause] += 1
        if duplicated:
            entry[3] += 1
        if delivered:
            entry[4] += delay_ms
            key = round(delay_ms, 2)
            hist = self.delays[j]
            hist[key] = hist.get(key, 0) + 1

    def _fold(self, before_tick: int | None) -> None:
        """Move the counts of poses of ticks < before_tick (all: None) into the totals."""
        for j, box in self.pending.items():
            if not box:
                continue
            total = self.counts[j]
            for seq in sorted(box) if before_tick is None else sorted(s for s in box if s < before_tick):
                e = box.pop(seq)
                for k in range(len(e)):
                    total[k] += e[k]

    # --- one decided tick ----------------------------------------------------------------
    def decided(self, tick: int, d: Decision, links: list[int], ages_ms: list[float],
                transit_ms: list[float], filtered: bool = False) -> None:
        """The Decision ``d`` of ``tick`` and the age (and transit) of each link's pose;
        ``filtered``: the safety filter is on, and ``d`` is what it gave back (its code and
        smallest barrier value are kept)."""
        self._fold(None if self.realtime else tick)
        mode = self.modes.setdefault(str(d.mode), len(self.modes))
        self.ticks.append(tick)
        self.rows.append((float(d.force[0]), float(d.force[1]), float(d.phi_rad),
                          float(d.phi_dot_radps), float(d.e_rad), 1.0 if d.active else 0.0,
                          float(d.weight), float(d.lyapunov_share), float(mode)))
        if filtered:
            self.filter_rows += (float(d.filter_code), min(d.barrier_min_mps, NO_BARRIER))
        for j, age, tr in zip(links, ages_ms, transit_ms, strict=False):
            key = round(age, 2) if self.realtime else age
            hist = self.ages[j]
            hist[key] = hist.get(key, 0) + 1
            if self.realtime:
                key = round(tr, 2)
                self.transit[j][key] = self.transit[j].get(key, 0) + 1
            acc = self.block.setdefault(j, [0.0, 0])
            acc[0] += age
            acc[1] += 1
        if tick % LINK_SERIES_EVERY == 0:
            for j in self.watch:
                done = self.block.pop(j, None)
                if done:
                    self.series += (float(tick), float(j), done[0] / done[1], float(self.counts[j][2]))

    def traced(self, tick: int, state_ns: int, law_start_ns: int, law_end_ns: int,
               cmd_put_ns: int) -> None:
        self.trace += (tick, state_ns, law_start_ns, law_end_ns, cmd_put_ns)

    def due(self, tick: int) -> bool:
        return tick >= self.next_due or len(self.rows) >= MAX_ROWS

    def report(self, tick: int, *, final: bool = False, rejected: Mapping[str, int] | None = None,
               cpu_s: float = 0.0, rss_peak_mb: float = 0.0) -> Report:
        """The rows since the last report and the counters so far (a final report first
        counts every pose received)."""
        if final:
            self._fold(None)
        self.next_due = (tick // self.every) * self.every + 2 * self.every - 1
        rejected = rejected or {}
        keys = sorted(rejected)[:32]
        links = self.watch
        c = [self.counts[j] for j in links]
        rep = Report(
            robot_id=self.robot_id, tick=tick, final=final,
            diag_ticks=np.array(self.ticks, dtype="<i8").tobytes(),
            diag=np.array(self.rows, dtype="<f8").reshape(-1, len(DIAG_COLUMNS)).tobytes(),
            modes=tuple(self.modes),
            link_from=tuple(links),
            link_sent=tuple(int(x[0]) for x in c), link_delivered=tuple(int(x[1]) for x in c),
            link_dropped=tuple(int(x[2]) for x in c), link_duplicated=tuple(int(x[3]) for x in c),
            link_delay_ms_sum=tuple(float(x[4]) for x in c),
            link_drop_causes=CAUSES,
            link_dropped_by=np.array([[int(n) for n in x[5:]] for x in c],
                                     dtype="<i8").reshape(-1, len(CAUSES)).tobytes(),
            link_delay_ms_p50=tuple(_pct(self.delays[j], 50) for j in links),
            link_delay_ms_p99=tuple(_pct(self.delays[j], 99) for j in links),
            link_age_ms_p50=tuple(_pct(self.ages[j], 50) for j in links),
            link_age_ms_p99=tuple(_pct(self.ages[j], 99) for j in links),
            link_transit_ms_p50=tuple(_pct(self.transit[j], 50) for j in links),
            link_transit_ms_p99=tuple(_pct(self.transit[j], 99) for j in links),
            link_series=np.array(self.series, dtype="<f8").tobytes(),
            rejected_keys=tuple(keys), rejected_counts=tuple(rejected[k] for k in keys),
            cpu_s=float(cpu_s), rss_peak_mb=float(rss_peak_mb),
            trace=np.array(self.trace, dtype="<i8").tobytes(),
            filter_rows=np.array(self.filter_rows, dtype="<f8").tobytes())
        self.ticks, self.rows, self.series, self.trace, self.filter_rows = [], [], [], [], []
        return rep


def _entry() -> list[float]:
    """A link's counters: sent, delivered, dropped, duplicated, delay ms sum, dropped by cause."""
    return [0, 0, 0, 0, 0.0, *([0] * len(CAUSES))]


def _pct(hist: Mapping[float, int], q: float) -> float:
    """The percentile, or -1.0 for none (the wire carries finite floats only)."""
    v = percentile_of_counts(hist, q)
    return -1.0 if v is None else float(v)
