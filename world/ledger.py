"""The link ledger of a run, and the channel the world runs (``network.model``), without
I/O: per watched link the mean distance and the channel's drops by cause, the delivered
share by distance, and the channel's decisions each robot is told in its next state.

The robots count what reached them (sent, delivered, dropped, delay: their reports); the
ledger adds what only the world knows (where the robots were, what the channel did);
``links_csv`` writes both side by side, one row per link (zswarm.world.record writes it).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from zswarm.protocol.config import WorldConfig
from zswarm.protocol.kinematics import Kin
from zswarm.protocol.links import faults, models
from zswarm.protocol.messages import Pose, encode

TOLD_MAX = 256                 # decisions a state carries (the message's array cap)
BIN_M = 5.0                    # the delivered share's distance bins
STAMP_NS = 1_700_000_000_000_000_000     # a wall-clock stamp's size (realtime poses carry one)
# then drop_<cause> for each of the model's causes (zswarm.protocol.links.models), then these
CSV_COLUMNS = ("from", "to", "sent", "delivered", "dropped", "delay_ms_mean", "delay_ms_p50",
               "delay_ms_p99", "age_ms_p50", "age_ms_p99", "distance_m_mean", "drop_fault",
               "drop_transport")


class Ledger:
    def __init__(self, config: WorldConfig) -> None:
        self.config = config
        self.ids = list(config.robot_ids)
        self.row = {rid: k for k, rid in enumerate(self.ids)}
        self.model = config.network_model
        self.channel = models.channel(self.model, dict(config.channel_table), len(self.ids),
                                        seed=config.seed, dt_s=config.dt_s)
        # watched links as rows: src -> [dst rows watching it]
        self.watchers: dict[int, list[int]] = {}
        for rid, srcs in config.watched.items():
            for j in srcs:
                if j in self.row and j != rid:
                    self.watchers.setdefault(self.row[j], []).append(self.row[rid])
        pairs = [(s, d) for s, ds in self.watchers.items() for d in ds]
        self.src_rows = np.array([s for s, _ in pairs], dtype=int)
        self.dst_rows = np.array([d for _, d in pairs], dtype=int)
        self.dist_sum = np.zeros(len(pairs))
        self.dist_n = 0
        self.pair_index = {p: k for k, p in enumerate(pairs)}
        self.pair_of = np.full((len(self.ids), len(self.ids)), -1, dtype=np.int64)   # [src, dst]
        for k, (a, b) in enumerate(pairs):
            self.pair_of[a, b] = k
        # per link, the channel's frames: delivered, then by the model's drop causes
        self.cause_names = models.causes(self.model)
        self.causes = np.zeros((len(pairs), 1 + len(self.cause_names)), dtype=np.int64)
        self.bins_sent_arr: np.ndarray | None = None        # frames per BIN_M bin, every pair
        self.bins_delivered_arr: np.ndarray | None = None
        self.told: dict[int, tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]] = {}
        self.untold = 0

    def sent(self, tick: int, state: np.ndarray, live: set[int]) -> None:
        """The live robots' poses of ``tick`` go out from ``state`` (rows x (x, y, theta, v,
        omega)): distances kept; with a channel, its decisions in this tick."""
        if len(self.src_rows):
            xy = state[:, :2]
            d = xy[self.src_rows] - xy[self.dst_rows]
            self.dist_sum += np.hypot(d[:, 0], d[:, 1])
            self.dist_n += 1
        ch = self.channel
        if ch is None:
            return
        rows = state.tolist()
        stamp = STAMP_NS if self.config.realtime else 0
        sizes = [len(encode(Pose(robot_id=rid, t_s=tick * self.config.dt_s, stamp_ns=stamp,
                                 kin=Kin.of_row(r, tick))))
                 for rid, r in zip(self.ids, rows, strict=True)]
        mask = np.array([rid in live for rid in self.ids])
        decided = ch.offer(tick, state[:, :2], sizes, mask) + ch.advance()
        self.told = {}
        if not decided:
            return
        n = len(self.ids)
        src = np.array([dec.src for dec in decided])
        seq = np.array([dec.seq for dec in decided])
        cause = np.array([dec.cause for dec in decided])                 # frames x rows
        delay_us = np.where(cause == 0, np.rint(np.nan_to_num(
            np.array([dec.delay_s for dec in decided]), nan=0.0) * 1e6), -1).astype(np.int64)
        others = np.arange(n)[None, :] != src[:, None]
        bins = (ch.dist[src] // BIN_M).astype(np.int64)[others]
        self.bins_sent_arr = _add(self.bins_sent_arr, np.bincount(bins))
        self.bins_delivered_arr = _add(self.bins_delivered_arr,
                                       np.bincount(bins, weights=(cause[others] == 0)))
        idx = self.pair_of[src]                                           # frames x rows: link or -1
        told = (idx >= 0) & mask[None, :]
        np.add.at(self.causes, (idx[told], cause[told]), 1)
        dsts, ks = np.nonzero(told.T)            # by receiver, each's frames in order
        if not len(dsts):
            return
        rows_to, froms = dsts.tolist(), np.array(self.ids)[src[ks]].tolist()
        seqs, delays = seq[ks].tolist(), delay_us[ks, dsts].tolist()
        cuts = (np.flatnonzero(np.diff(dsts)) + 1).tolist()
        for a, b in zip([0, *cuts], [*cuts, len(rows_to)], strict=True):
            if b - a > TOLD_MAX:
                self.untold += b - a - TOLD_MAX
                b = a + TOLD_MAX
            self.told[self.ids[rows_to[a]]] = (tuple(froms[a:b]), tuple(seqs[a:b]), tuple(delays[a:b]))

    def distance_m(self, src: int, dst: int) -> float | None:
        k = self.pair_index.get((self.row.get(src, -1), self.row.get(dst, -1)))
        if k is None or not self.dist_n:
            return None
        return float(self.dist_sum[k] / self.dist_n)

    def link_causes(self, src: int, dst: int) -> dict[str, int]:
        k = self.pair_index.get((self.row.get(src, -1), self.row.get(dst, -1)))
        if k is None or self.channel is None:
            return {}
        return self._by_cause(self.causes[k])

    def _by_cause(self, counts: np.ndarray) -> dict[str, int]:
        """A row of ``causes`` (delivered, then the model's drop causes) as {cause: drops}."""
        return {name: int(counts[1 + i]) for i, name in enumerate(self.cause_names)}

    def summary(self) -> dict[str, Any]:
        """summary.json's ``network``: the model, its channel's totals and the delivered
        share by distance (every pair of robots, BIN_M bins)."""
        out: dict[str, Any] = {"model": self.model}
        if self.channel is None:
            return out
        c = (self.causes.sum(axis=0) if len(self.causes)
             else np.zeros(1 + len(self.cause_names), dtype=np.int64))
        frames = int(c.sum())
        out.update({"settings": dict(self.config.channel_table),
                    "watched_frames": frames,
                    "watched_delivered_share": float(c[0] / frames) if frames else None,
                    "watched_drops": self._by_cause(c),
                    "untold": self.untold,
                    "delivered_share_by_distance": [
                        {"from_m": b * BIN_M, "to_m": (b + 1) * BIN_M, "frames": int(n),
                         "delivered_share": float(self.bins_delivered_arr[b] / n)}
                        for b, n in enumerate(self.bins_sent_arr if self.bins_sent_arr is not None else [])
                        if n and self.bins_delivered_arr is not None]})
        return out


def _add(total: np.ndarray | None, more: np.ndarray) -> np.ndarray:
    if total is None:
        return more.astype(float)
    if len(more) > len(total):
        total = np.concatenate([total, np.zeros(len(more) - len(total))])
    total[:len(more)] += more
    return total


def write_links_csv(run_dir: str, links: dict[str, Any], ledger: Ledger) -> None:
    """links.csv of a run directory, written whole (zswarm.world.record.write_atomic)."""
    import os

    from zswarm.world import record
    record.write_atomic(os.path.join(run_dir, "links.csv"), links_csv(links, ledger))


def links_csv(links: dict[str, Any], ledger: Ledger) -> str:
    """links.csv: one row per link of summary.json's ``links`` (what the robots counted)
    beside the ledger's distance and drops by cause. ``drop_fault``: the emulated faults'
    drops (the robot's drops the channel did not make), then ``drop_fault_<cause>`` for
    each of ``zswarm.protocol.links.faults.CAUSES`` but the channel's, as the robot put its drops
    down (empty when its reports carried none); ``drop_transport``: poses sent but never
    counted at the robot (Zenoh's own; the robot counts the poses of ticks before its last
    report's, so the run's last tick is not one of them)."""
    names = ledger.cause_names
    fault_causes = faults.CAUSES[1:]
    lines = [",".join(CSV_COLUMNS[:CSV_COLUMNS.index("drop_fault")] + tuple(f"drop_{c}" for c in names)
                      + ("drop_fault", *(f"drop_fault_{c}" for c in fault_causes), "drop_transport"))]
    for key, v in links.items():
        j, i = (int(x) for x in key.split("->"))
        causes = ledger.link_causes(j, i)
        radio_drops = sum(causes.values())
        by = v.get("dropped_by")
        dist = ledger.distance_m(j, i)
        sent = ledger.dist_n if dist is not None else v["sent"]
        row = [j, i, v["sent"], v["delivered"], v["dropped"], v["delay_ms_mean"], v["delay_ms_p50"],
               v["delay_ms_p99"], v["age_ms_p50"], v["age_ms_p99"], dist,
               *(causes.get(c, 0) for c in names),
               max(0, v["dropped"] - radio_drops),
               *((by.get(c, 0) if by is not None else None) for c in fault_causes),
               max(0, sent - v["sent"] - 1)]
        lines.append(",".join(_cell(x) for x in row))
    return "\n".join(lines) + "\n"


def _cell(x: Any) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return "" if not math.isfinite(x) else f"{x:.6g}"
    return str(x)


