"""The robots' reports, put together tick by tick: pure bookkeeping, no I/O.

A robot's command carries actuation only; what its law and links did comes in a
``Report`` every few ticks (``zswarm.agents.report``). The world hands each tick on (to
diagnostics.csv, the orientation monitor and the replay) once every robot expected at
that tick has reported it, in tick order, whatever order the reports came in: the files
are then a function of the run, not of the timing. A lost robot is not waited for.
"""
from __future__ import annotations

import math
import zlib
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from zswarm.protocol.messages import DIAG_COLUMNS, Report

FILTER_COLUMNS = ("filter", "barrier_min_mps")   # after DIAG_COLUMNS when the filter is on
DIAG_ARRAY_COLUMNS = 8                          # the replay's columns (diag_array)

_COL = {name: k for k, name in enumerate(DIAG_COLUMNS + FILTER_COLUMNS)}
ROW_COLUMNS = len(_COL)                          # a released row: DIAG_COLUMNS, the filter's


@dataclass(frozen=True, slots=True, kw_only=True)
class Released:
    """Ticks handed on at once (``ReportsByTick.release``): every robot's row of each tick in
    one block, binary columns from the reports to the files without a row of Python."""
    ids: tuple[int, ...]                 # the robots, in the order of the blocks' second axis
    ticks: np.ndarray                    # (T,) int64: consecutive ticks
    rows: np.ndarray                     # (T, N, ROW_COLUMNS) float64, NaN where no row came
    present: np.ndarray                  # (T, N) bool: the robot reported that tick
    filtered: np.ndarray                 # (T, N) bool: its row carried the filter's columns
    modes: tuple[tuple[str, ...], ...]   # each robot's mode names (a row's mode indexes them)
    series: dict[int, np.ndarray]        # {robot: its link series rows of these ticks}

    def __len__(self) -> int:
        return len(self.ticks)

    def column(self, name: str) -> np.ndarray:
        """(T, N) values of one of DIAG_COLUMNS or FILTER_COLUMNS."""
        return self.rows[..., _COL[name]]

    def at(self, i: int) -> dict[int, np.ndarray]:
        """{robot: its row} of the i-th tick (the robots that reported it)."""
        return {rid: self.rows[i, k, :ROW_COLUMNS if self.filtered[i, k] else len(DIAG_COLUMNS)]
                for k, rid in enumerate(self.ids) if self.present[i, k]}

    def mode_names(self) -> np.ndarray:
        """(T, N) object array: the name of each row's mode ("" where none)."""
        longest = max((len(names) for names in self.modes), default=0)
        table = np.full((len(self.modes), longest + 1), "", dtype=object)   # last: ""
        for k, names in enumerate(self.modes):
            table[k, :len(names)] = names
        counts = np.array([len(names) for names in self.modes], dtype=float)
        idx = np.trunc(self.rows[..., _COL["mode"]])           # a float column: int() of it
        ok = self.present & (idx >= 0) & (idx < counts[None, :])   # NaN: not ok
        pick = np.where(ok, idx, longest).astype(np.int64)
        return table[np.arange(len(self.modes))[None, :], pick]


class ReportsByTick:
    SUSPICIONS_MAX = 4096        # each robot flags a neighbour once: N x neighbours at most

    def __init__(self, ids: list[int], *, realtime: bool) -> None:
        self.ids = list(ids)
        self.index = {rid: k for k, rid in enumerate(self.ids)}
        self.realtime = realtime
        self.through: dict[int, int] = {rid: -1 for rid in self.ids}   # last tick reported
        # the reported rows not handed on yet: tick t of robot k at [t % capacity, k], for
        # t in [released, released + capacity) (grown when a report reaches beyond)
        self._capacity = 0
        self._rows: np.ndarray = np.empty((0, len(self.ids), ROW_COLUMNS))
        self._present: np.ndarray = np.zeros((0, len(self.ids)), dtype=bool)
        self._filtered: np.ndarray = np.zeros((0, len(self.ids)), dtype=bool)
        self._grow(128)
        self.modes: dict[int, tuple[Any, ...]] = {rid: () for rid in self.ids}
        self.series: dict[int, list[np.ndarray]] = {rid: [] for rid in self.ids}
        self.final: set[int] = set()
        self.links: dict[str, dict[str, Any]] = {}
        self.rejected_at_robots: dict[str, int] = {}
        self.named_keys: dict[int, int] = {}      # distinct rejected keys named, per robot
        self.cpu_s: dict[int, float] = {}
        self.rss_peak_mb: dict[int, float] = {}   # robots that measure it (not in process)
        # (observer, suspect, tick, check): the neighbours robots caught lying (zswarm.agents.trust)
        self.suspicions: list[tuple[int, int, int, int]] = []
        self.suspected: set[tuple[int, int]] = set()              # (observer, suspect)
        self.new_suspicions: list[tuple[int, int, int, int]] = []  # of the last report taken
        self.last_digest: dict[int, tuple[int, bool, int]] = {}   # robot -> (tick, final, crc32 of rows)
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

    def repeated(self, rep: Report) -> bool:
        """Whether ``rep`` is its robot's last report again (a robot answers a state sent
        again after the world's stop as it did the first time, report included)."""
        last = self.last_digest.get(rep.robot_id)
        return (last is not None and last[:2] == (rep.tick, rep.final)      # rows read only then
                and last[2] == zlib.crc32(rep.diag))

    def take(self, rep: Report) -> None:
        """One report (already decoded, checked to come from its robot's key and within
        ``problem``'s bounds)."""
        rid = rep.robot_id
        self.last_digest[rid] = (rep.tick, rep.final, zlib.crc32(rep.diag))
        if rid not in self.index or rid in self.final:
            return
        ticks, rows = rep.diag_rows()
        filters = rep.filter_array()
        if len(filters) == len(rows) and len(rows):     # the safety filter's two columns
            rows = np.concatenate([rows, filters], axis=1)
        keep = ticks >= self.released
        if keep.any():
            ticks, rows = ticks[keep], rows[keep]
            self._grow(int(ticks.max()) + 1 - self.released)
            at, k = ticks % self._capacity, self.index[rid]
            self._rows[at, k, :rows.shape[1]] = rows
            self._present[at, k] = True
            self._filtered[at, k] = rows.shape[1] == ROW_COLUMNS
        self.modes[rid] = rep.modes
        self.through[rid] = max(self.through[rid], rep.tick)
        series = rep.series_rows()
        if len(series):
            self.series[rid].append(series[series[:, 0] <= rep.tick])
        if rep.final:
            self.final.add(rid)
        self.cpu_s[rid] = rep.cpu_s
        self.new_suspicions = []
        s = rep.suspects
        for i in range(0, len(s) - 2, 3):   # a robot catches a neighbour once: repeats ignored
            if len(self.suspicions) >= self.SUSPICIONS_MAX or (rid, s[i]) in self.suspected:
                continue
            self.suspected.add((rid, s[i]))
            row = (rid, s[i], s[i + 1], s[i + 2])
            self.suspicions.append(row)
            self.new_suspicions.append(row)
        if rep.rss_peak_mb > 0:
            self.rss_peak_mb[rid] = max(rep.rss_peak_mb, self.rss_peak_mb.get(rid, 0.0))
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
        p50 = rep.link_delay_ms_p50 if len(rep.link_delay_ms_p50) == n else (-1.0,) * n
        p99 = rep.link_delay_ms_p99 if len(rep.link_delay_ms_p99) == n else (-1.0,) * n
        by = dropped_by(rep)
        for k, j in enumerate(rep.link_from):
            self.links[f"{j}->{rid}"] = {
                "delay_ms_p50": _none(p50[k]), "delay_ms_p99": _none(p99[k]),
                "sent": rep.link_sent[k], "delivered": rep.link_delivered[k],
                "dropped": rep.link_dropped[k], "duplicated": rep.link_duplicated[k],
                "delay_ms_sum": rep.link_delay_ms_sum[k],
                "age_ms_p50": _none(rep.link_age_ms_p50[k]), "age_ms_p99": _none(rep.link_age_ms_p99[k]),
                "transit_ms_p50": _none(rep.link_transit_ms_p50[k]),
                "transit_ms_p99": _none(rep.link_transit_ms_p99[k]),
                "dropped_by": by[k] if by else None}

    def _grow(self, ticks: int) -> None:
        """Room for ``ticks`` ticks from ``released`` on (doubled as needed, the held rows
        kept at their ticks)."""
        if ticks <= self._capacity:
            return
        cap = max(2 * self._capacity, ticks, 128)
        n = len(self.ids)
        rows = np.full((cap, n, ROW_COLUMNS), np.nan)
        present = np.zeros((cap, n), dtype=bool)
        filtered = np.zeros((cap, n), dtype=bool)
        if self._capacity:
            held = np.arange(self.released, self.released + self._capacity)
            rows[held % cap] = self._rows[held % self._capacity]
            present[held % cap] = self._present[held % self._capacity]
            filtered[held % cap] = self._filtered[held % self._capacity]
        self._rows, self._present, self._filtered, self._capacity = rows, present, filtered, cap

    def complete_through(self, expected: Iterable[int], stepped: int) -> int:
        """Ticks below this one have been stepped by the world and reported by every
        expected robot (a robot that sent its final report is waited for no more)."""
        return min([stepped] + [self.through[r] + 1 for r in expected if r not in self.final])

    def release(self, upto: int) -> Released:
        """Ticks [released, upto) as one block (``Released``), with the link series rows of
        those ticks."""
        first = self.released
        count = max(0, upto - first)
        self._grow(count)
        at = np.arange(first, first + count) % self._capacity
        rows, present, filtered = self._rows[at], self._present[at], self._filtered[at]   # copies
        self._rows[at] = np.nan
        self._present[at] = False
        self._filtered[at] = False
        series = {}
        for rid, chunks in self.series.items():
            if not chunks:
                continue
            later: list[np.ndarray] = []
            now_rows: list[np.ndarray] = []
            for c in chunks:                  # a chunk's rows come in tick order
                if c[0, 0] >= upto:
                    later.append(c)
                elif c[-1, 0] < upto:
                    now_rows.append(c)
                else:
                    mask = c[:, 0] < upto
                    now_rows.append(c[mask])
                    later.append(c[~mask])
            self.series[rid] = later
            if now_rows:
                series[rid] = np.concatenate(now_rows)
        self.released = max(self.released, upto)
        return Released(ids=tuple(self.ids), ticks=np.arange(first, first + count, dtype=np.int64),
                        rows=rows, present=present, filtered=filtered,
                        modes=tuple(self.modes[rid] for rid in self.ids), series=series)

    def links_summary(self) -> dict[str, Any]:
        """``links`` of summary.json: {"j->i": {sent, delivered, dropped, ...}}."""
        out = {}
        for key in sorted(self.links, key=lambda k: tuple(map(int, k.split("->")))):
            c = self.links[key]
            sent, delivered = c["sent"], c["delivered"]
            out[key] = {"sent": sent, "delivered": delivered, "dropped": c["dropped"],
                        "dropped_by": c.get("dropped_by"), "duplicated": c["duplicated"],
                        "drop_ratio": c["dropped"] / sent if sent else 0.0,
                        "delay_ms_mean": c["delay_ms_sum"] / delivered if delivered else 0.0,
                        "delay_ms_p50": c["delay_ms_p50"], "delay_ms_p99": c["delay_ms_p99"],
                        "age_ms_p50": c["age_ms_p50"], "age_ms_p99": c["age_ms_p99"]}
            if self.realtime:
                out[key]["transit_ms_p50"] = c["transit_ms_p50"]
                out[key]["transit_ms_p99"] = c["transit_ms_p99"]
        return out


def dropped_by(rep: Report) -> list[dict[str, int]] | None:
    """Per link of ``rep.link_from``, its dropped poses by cause ({cause: count}, every cause
    the robot named); None when the report has none or they do not fit its links."""
    causes, raw = rep.link_drop_causes, rep.link_dropped_by
    n = len(rep.link_from)
    if not causes or len(raw) != 8 * n * len(causes):
        return None
    rows = np.frombuffer(raw, dtype="<i8").reshape(n, len(causes))
    return [{c: int(v) for c, v in zip(causes, row, strict=True)} for row in rows]


def drop_ratio(links: dict[str, Any]) -> float:
    """summary.json's ``drop_ratio``: poses dropped over poses sent, every link of ``links``."""
    sent = sum(v["sent"] for v in links.values())
    return sum(v["dropped"] for v in links.values()) / sent if sent else 0.0


def _none(v: float) -> float | None:
    return None if v < 0 or math.isnan(v) else v


def diag_block(rel: Released) -> np.ndarray:
    """The replay's diagnostics of released ticks: ticks x robots x (force_x, force_y, phi, e
    or NaN when inactive, lyapunov share, 1.0 when the robot reported that tick, the safety
    filter's code and smallest barrier value, NaN when it was off); NaN where no row."""
    r = rel.rows
    out = np.full(r.shape[:2] + (DIAG_ARRAY_COLUMNS,), np.nan)
    out[..., 0] = r[..., _COL["force_x"]]
    out[..., 1] = r[..., _COL["force_y"]]
    out[..., 2] = r[..., _COL["phi_rad"]]
    out[..., 3] = np.where(r[..., _COL["active"]] != 0, r[..., _COL["e_rad"]], np.nan)
    out[..., 4] = r[..., _COL["lyapunov_share"]]
    out[..., 5] = np.where(rel.present, 1.0, np.nan)
    out[..., 6:] = np.where(rel.filtered[..., None], r[..., len(DIAG_COLUMNS):], np.nan)
    return out


def last_active_errors(rel: Released) -> list[float]:
    """The orientation errors e_i of the last released tick with a robot whose |F_i| was above
    the dead band, in robot order (empty: none had)."""
    active = rel.present & (rel.rows[..., _COL["active"]] != 0)
    ticks = np.flatnonzero(active.any(axis=1))
    if not len(ticks):
        return []
    t = int(ticks[-1])
    return [float(e) for e in rel.rows[t, active[t], _COL["e_rad"]]]
