"""The robots' reports, put together tick by tick: pure bookkeeping, no I/O.

A robot's command carries actuation only; what its law and links did comes in a
``Report`` every few ticks (``zswarm.agents.report``). The world hands each tick on (to
diagnostics.csv, the orientation monitor and the replay) once every robot expected at
that tick has reported it, in tick order, whatever order the reports came in: the files
are then a function of the run, not of the timing. A lost robot is not waited for.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from zswarm.protocol.messages import DIAG_COLUMNS, Report

Row = np.ndarray | Sequence[float]          # one robot's released row of DIAG_COLUMNS (and the filter's)

FILTER_COLUMNS = ("filter", "barrier_min_mps")   # after DIAG_COLUMNS when the filter is on
DIAG_ARRAY_COLUMNS = 8                          # the replay's columns (diag_array)

_COL = {name: k for k, name in enumerate(DIAG_COLUMNS + FILTER_COLUMNS)}


class ReportsByTick:
    def __init__(self, ids: list[int], *, realtime: bool) -> None:
        self.ids = list(ids)
        self.index = {rid: k for k, rid in enumerate(self.ids)}
        self.realtime = realtime
        self.through: dict[int, int] = {rid: -1 for rid in self.ids}   # last tick reported
        self.rows: dict[int, dict[int, np.ndarray]] = {rid: {} for rid in self.ids}
        self.modes: dict[int, tuple[Any, ...]] = {rid: () for rid in self.ids}
        self.series: dict[int, list[np.ndarray]] = {rid: [] for rid in self.ids}
        self.final: set[int] = set()
        self.links: dict[str, dict[str, Any]] = {}
        self.rejected_at_robots: dict[str, int] = {}
        self.named_keys: dict[int, int] = {}      # distinct rejected keys named, per robot
        self.cpu_s: dict[int, float] = {}
        self.first_cpu: dict[int, tuple[int, float]] = {}   # (tick, cpu_s) of its first report
        self.released = 0                       # ticks < released have been handed on

    def steady_cpu_s(self, from_tick: int) -> float | None:
        """The robots' CPU after their report of tick ``from_tick - 1`` (the first, at the
        end of the first flush) to their last; None unless every robot's first report is
        that one."""
        if not self.first_cpu or any(t != from_tick - 1 for t, _ in self.first_cpu.values()):
            return None
        return sum(self.cpu_s[rid] - c for rid, (_, c) in self.first_cpu.items())

    REJECTED_KEYS_MAX = 64          # distinct keys a robot's reports may name, in all

    def problem(self, rep: Report, now_tick: int) -> str | None:
        """Why a report (decoded, from its robot's key) is out of bounds, or None: its
        tick and its rows' ticks within what the robot can have decided by the world's
        tick ``now_tick`` and after its last report, its links from robots of the run."""
        rid = rep.robot_id
        if rep.tick > now_tick:
            return f"report tick {rep.tick} beyond the world's tick {now_tick}"
        if rep.tick < self.through[rid]:
            return f"report tick {rep.tick} behind its last report's ({self.through[rid]})"
        ticks = np.frombuffer(rep.diag_ticks, dtype="<i8")
        if len(ticks) and (ticks.min() <= self.through[rid] or ticks.max() > rep.tick):
            return (f"report rows of ticks {int(ticks.min())}..{int(ticks.max())} outside "
                    f"({self.through[rid]}, {rep.tick}]")
        if any(j not in self.index for j in rep.link_from):
            return "report links from robots not in this run"
        return None

    def take(self, rep: Report) -> None:
        """One report (already decoded, checked to come from its robot's key and within
        ``problem``'s bounds)."""
        rid = rep.robot_id
        if rid not in self.index or rid in self.final:
            return
        ticks, rows = rep.diag_rows()
        filters = rep.filter_array()
        if len(filters) == len(rows) and len(rows):     # the safety filter's two columns
            rows = np.concatenate([rows, filters], axis=1)
        box = self.rows[rid]
        for t, row in zip(ticks.tolist(), rows, strict=False):
            if t >= self.released:
                box[t] = row
        self.modes[rid] = rep.modes
        self.through[rid] = max(self.through[rid], rep.tick)
        series = rep.series_rows()
        if len(series):
            self.series[rid].append(series[series[:, 0] <= rep.tick])
        if rep.final:
            self.final.add(rid)
        self.cpu_s[rid] = rep.cpu_s
        self.first_cpu.setdefault(rid, (rep.tick, rep.cpu_s))
        for key, n in zip(rep.rejected_keys, rep.rejected_counts, strict=False):
            name = f"{key} (at robot {rid})"
            if name not in self.rejected_at_robots:
                if self.named_keys.get(rid, 0) >= self.REJECTED_KEYS_MAX:
                    name = f"(further keys) (at robot {rid})"
                else:
                    self.named_keys[rid] = self.named_keys.get(rid, 0) + 1
            self.rejected_at_robots[name] = n
        n = len(rep.link_from)
        cols = (rep.link_sent, rep.link_delivered, rep.link_dropped, rep.link_duplicated,
                rep.link_delay_ms_sum, rep.link_age_ms_p50, rep.link_age_ms_p99,
                rep.link_transit_ms_p50, rep.link_transit_ms_p99)
        if any(len(c) != n for c in cols):       # ragged: keep what came before
            return
        for k, j in enumerate(rep.link_from):
            self.links[f"{j}->{rid}"] = {
                "sent": rep.link_sent[k], "delivered": rep.link_delivered[k],
                "dropped": rep.link_dropped[k], "duplicated": rep.link_duplicated[k],
                "delay_ms_sum": rep.link_delay_ms_sum[k],
                "age_ms_p50": _none(rep.link_age_ms_p50[k]), "age_ms_p99": _none(rep.link_age_ms_p99[k]),
                "transit_ms_p50": _none(rep.link_transit_ms_p50[k]),
                "transit_ms_p99": _none(rep.link_transit_ms_p99[k])}

    def complete_through(self, expected: Iterable[int], stepped: int) -> int:
        """Ticks below this one have been stepped by the world and reported by every
        expected robot (a robot that sent its final report is waited for no more)."""
        return min([stepped] + [self.through[r] + 1 for r in expected if r not in self.final])

    def release(self, upto: int) -> tuple[list[tuple[int, dict[int, np.ndarray]]], dict[int, np.ndarray]]:
        """Ticks [released, upto) as (tick, {robot: row of DIAG_COLUMNS}, {robot: modes}),
        in order; then the link series rows of those ticks as {robot: rows}."""
        out = []
        for t in range(self.released, upto):
            out.append((t, {rid: self.rows[rid].pop(t) for rid in self.ids if t in self.rows[rid]}))
        series = {}
        for rid, chunks in self.series.items():
            keep, now = [], []
            for c in chunks:
                mask = c[:, 0] < upto
                if mask.any():
                    now.append(c[mask])
                if (~mask).any():
                    keep.append(c[~mask])
            self.series[rid] = keep
            if now:
                series[rid] = np.concatenate(now)
        self.released = max(self.released, upto)
        return out, series

    def mode_of(self, rid: int, row: Row) -> str:
        m = int(row[_COL["mode"]])
        names = self.modes[rid]
        return names[m] if 0 <= m < len(names) else ""

    def links_summary(self) -> dict[str, Any]:
        """``links`` of summary.json: {"j->i": {sent, delivered, dropped, ...}}."""
        out = {}
        for key in sorted(self.links, key=lambda k: tuple(map(int, k.split("->")))):
            c = self.links[key]
            sent, delivered = c["sent"], c["delivered"]
            out[key] = {"sent": sent, "delivered": delivered, "dropped": c["dropped"],
                        "duplicated": c["duplicated"],
                        "drop_ratio": c["dropped"] / sent if sent else 0.0,
                        "delay_ms_mean": c["delay_ms_sum"] / delivered if delivered else 0.0,
                        "age_ms_p50": c["age_ms_p50"], "age_ms_p99": c["age_ms_p99"]}
            if self.realtime:
                out[key]["transit_ms_p50"] = c["transit_ms_p50"]
                out[key]["transit_ms_p99"] = c["transit_ms_p99"]
        return out


def drop_ratio(links: dict[str, Any]) -> float:
    """summary.json's ``drop_ratio``: poses dropped over poses sent, every link of ``links``."""
    sent = sum(v["sent"] for v in links.values())
    return sum(v["dropped"] for v in links.values()) / sent if sent else 0.0


def _none(v: float) -> float | None:
    return None if v < 0 or math.isnan(v) else v


def diag_array(ids: list[int], rows: Mapping[int, np.ndarray]) -> np.ndarray:
    """The replay's per-tick diagnostics: robots x (force_x, force_y, phi, e or NaN when
    inactive, lyapunov share, 1.0 when the robot reported this tick, the safety filter's
    code and smallest barrier value, NaN when it was off)."""
    out = np.full((len(ids), DIAG_ARRAY_COLUMNS), np.nan)
    for k, rid in enumerate(ids):
        row = rows.get(rid)
        if row is not None:
            out[k, :6] = (row[_COL["force_x"]], row[_COL["force_y"]], row[_COL["phi_rad"]],
                          row[_COL["e_rad"]] if row[_COL["active"]] else np.nan,
                          row[_COL["lyapunov_share"]], 1.0)
            filt = filter_of(row)
            if filt is not None:
                out[k, 6:] = filt
    return out


def active_errors(rows: Mapping[int, np.ndarray]) -> list[float]:
    """|F_i| above the dead band: the orientation errors of that tick."""
    return [float(r[_COL["e_rad"]]) for r in rows.values() if r[_COL["active"]]]


def filter_of(row: Row) -> tuple[int, float] | None:
    """(code, smallest barrier value) of a released row, or None when the filter was off."""
    if len(row) < len(DIAG_COLUMNS) + len(FILTER_COLUMNS):
        return None
    return int(row[_COL["filter"]]), float(row[_COL["barrier_min_mps"]])
