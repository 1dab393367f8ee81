"""The run's rerun recording (``replay.rrd``), written only by the world's recorder process
(zswarm.world.recorder), from the ticks and events the world sends it.

Timelines: ``tick`` (sequence) and ``sim_time`` (duration, seconds). Entities:

- ``/map/obstacles``, ``/map/target`` (static)
- ``/map/robots/<id>`` position (a circle of the robot's radius) and three arrows: its
  heading, its desired heading phi (a unit arrow) and the resultant force F_i (the last
  two of zero length while it reported none), one row a tick; ``.../trail`` the path so
  far: one segment every ``TRAIL_EVERY`` ticks, shown from the start up to the time cursor
  by the blueprint's visible time range on that entity (the path is never logged again in
  full). Colours, radii and labels are static: only what moves is logged per tick.
- ``/map/edges`` the desired formation edges, coloured green (exact) to red (>= 0.5 m off)
- ``/events`` text log: collisions, arrival, robot lost, rejected messages
- ``/series/orientation_error/<id>`` e_i (only while |F_i| is above the dead band),
  ``/series/edge_error`` (one line per desired edge, named "i-j"), ``/series/speed/<id>``,
  ``/series/lyapunov`` (the sum of the robots' shares of W, eq. 12; the potential law's runs
  only), ``/series/link/<i>/age_ms`` and ``.../dropped``: one
  line per incoming link j -> i of robot i (named "j->i"), the mean age of the pose robot i
  used from robot j and the drops on that link so far, every LINK_SERIES_EVERY ticks
- ``/series/barrier/<id>`` the smallest safety barrier value h of robot i's filter at each
  tick a constraint was near, ``/series/filter/<id>`` what its filter did (0 kept the
  law's command, 1 changed it, 2 found none safe and braked); ``/formation/slots`` (static)
  the slot each robot took (formation.assign)

Per-tick data is buffered by the world and sent in columns every ``flush_every_ticks``
ticks, then the file is flushed: never on a wall-clock timer, so equal runs give equal
files, and after a crash everything up to the last flush is readable.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from zswarm.protocol import formation

APP_ID = "zswarm"
TRAIL_EVERY = 10
PALETTE = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
           (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]


def robot_color(k: int) -> tuple[Any, ...]:
    return PALETTE[k % len(PALETTE)]


def blueprint(ids: Sequence[int] = (), *, with_w: bool = True) -> rrb.Blueprint:
    """The viewer's layout; ``with_w``: the Lyapunov W view (law 11's function: the
    potential law's runs only)."""
    whole_past = rrb.VisibleTimeRanges(rrb.VisibleTimeRange(
        "tick", start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative()))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(origin="/map", name="map",
                              overrides={f"/map/robots/{rid}/trail": whole_past for rid in ids}),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/series/orientation_error", name="orientation error e_i (rad)"),
                rrb.TimeSeriesView(origin="/series/edge_error", name="edge error (m)"),
                rrb.TimeSeriesView(origin="/series/speed", name="speed (m/s)"),
                *([rrb.TimeSeriesView(origin="/series/lyapunov", name="Lyapunov W")] if with_w else []),
                rrb.TimeSeriesView(origin="/series/link", name="links: pose age (ms), drops"),
                rrb.TextLogView(origin="/events", name="events"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


class Replay:
    """The recording written to ``path`` or, given ``url``, streamed to a rerun viewer
    there (the live view, zswarm.world.live): the same entities either way."""

    def __init__(self, sc: Mapping[str, Any], path: str | None, recording_id: str, *,
                 url: str | None = None) -> None:
        self.sc = sc
        self.recording_id = recording_id
        # no time-based batching: chunk boundaries then depend only on the ticks, so equal
        # runs give equal files (`rerun rrd compare`)
        self.rec = rr.RecordingStream(APP_ID, recording_id=recording_id,
                                      batcher_config=rr.ChunkBatcherConfig.NEVER())
        self.ids = [r["id"] for r in sc["robots"]]
        self.with_w = not formation.leader_follower_law(sc["formation"])
        if url is not None:
            self.rec.connect_grpc(url, default_blueprint=blueprint(self.ids, with_w=self.with_w))
        else:
            assert path is not None, "a recording with no viewer URL goes to a file"
            self.rec.save(path, default_blueprint=blueprint(self.ids, with_w=self.with_w))
        self.radius = sc["robot"]["radius_m"]
        self.edges = formation.edges(sc)
        index = {rid: k for k, rid in enumerate(self.ids)}
        self._edge_i = np.array([index[i] for i, _, _ in self.edges], dtype=np.int64)
        self._edge_j = np.array([index[j] for _, j, _ in self.edges], dtype=np.int64)
        self._edge_d = np.array([d for _, _, d in self.edges], dtype=float)
        self.trail_end: dict[int, tuple[Any, ...]] = {}      # the last trail point of each robot
        self.senders = {rid: formation.watched_by(sc, rid) for rid in self.ids}
        self._static()

    def _static(self) -> None:
        obs = self.sc["obstacles"]
        if obs:
            self.rec.log("/map/obstacles", rr.Ellipses2D(
                centers=[o["center_m"] for o in obs],
                half_sizes=[[o["radius_m"]] * 2 for o in obs], colors=[(90, 90, 90)],
                labels=[f"obstacle {i}" for i in range(len(obs))]), static=True)
        self.rec.log("/map/target", rr.Points2D([self.sc["target"]["position_m"]], radii=[0.3],
                                                colors=[(220, 20, 60)], labels=["target"]),
                     static=True)
        from zswarm.protocol import formation
        slots = formation.assignment(self.sc)
        self.rec.log("/formation/slots", rr.TextDocument(
            "robot -> slot (formation.assign = " + self.sc["formation"].get("assign", "ids") + ")\n"
            + "\n".join(f"{rid} -> {k}" for rid, k in sorted(slots.items()))), static=True)
        if self.edges:
            self.rec.log("/series/edge_error", rr.SeriesLines(names=[f"{i}-{j}" for i, j, _ in self.edges]),
                         static=True)
        lies = {a["robot"]: a for a in self.sc.get("attacks", [])}   # marked by their label
        for k, rid in enumerate(self.ids):
            col = robot_color(k)
            base = f"/map/robots/{rid}"
            label = f"robot {rid}"
            if rid in lies:
                label += f" (lies: {lies[rid]['kind']} from {lies[rid]['start_s']:g} s)"
            self.rec.log(base, rr.Points2D.from_fields(radii=[self.radius], colors=[col],
                                                       labels=[label]),
                         rr.Arrows2D.from_fields(colors=[col, (60, 60, 230), (230, 60, 60)]), static=True)
            self.rec.log(f"{base}/trail", rr.LineStrips2D.from_fields(colors=[col], radii=[0.03]),
                         static=True)
            links = [f"{j}->{rid}" for j in self.senders[rid]]
            if links:
                for series in ("age_ms", "dropped"):
                    self.rec.log(f"/series/link/{rid}/{series}", rr.SeriesLines(names=links), static=True)
            self.rec.log(f"/series/speed/{rid}", rr.SeriesLines(colors=[robot_color(k)],
                                                               names=[f"robot {rid}"]), static=True)
            self.rec.log(f"/series/orientation_error/{rid}",
                         rr.SeriesPoints(colors=[robot_color(k)], names=[f"robot {rid}"],
                                         marker_sizes=[1.5]), static=True)

    def log_event(self, ev: dict[str, Any]) -> None:
        self.rec.set_time("tick", sequence=ev["tick"])
        self.rec.set_time("sim_time", duration=ev["t_s"])
        level = {"collision": "ERROR", "robot-lost": "WARN", "rejected": "WARN",
                 "late-command": "WARN", "filter-infeasible": "WARN",
                 "stalled": "WARN"}.get(ev["kind"], "INFO")
        self.rec.log("/events", rr.TextLog(f"{ev['kind']}: {ev['text']}", level=level))

    def _send(self, entity: str, rows: np.ndarray, columns: Any) -> None:
        """One ``send_columns`` for the buffered ticks selected by the boolean ``rows``."""
        if not rows.any():
            return
        self.rec.send_columns(entity, indexes=[
            rr.TimeColumn("tick", sequence=self._ticks[rows]),
            rr.TimeColumn("sim_time", duration=self._times[rows])], columns=columns)

    def write(self, batch: tuple[Any, ...], *, flush: bool = True) -> None:
        """One batch of ticks (``zswarm.world.recorder.TickBuffer.take``) into the file,
        then flush it (``flush``; a live stream does not wait on its viewer)."""
        ticks, times, st, dg, links = batch       # st: ticks x robots x 5, dg: x 6
        if len(ticks):
            self._ticks = np.asarray(ticks, dtype=np.int64)
            self._times = np.asarray(times, dtype=np.float64)
            every = np.ones(len(ticks), dtype=bool)
            n = len(ticks)
            for k, rid in enumerate(self.ids):
                xy, th = st[:, k, :2], st[:, k, 2]
                has = dg[:, k, 5] == 1.0
                # one entity, one row a tick: the robot's disc and three arrows, its
                # heading, its desired heading phi and its force F_i (the last two of zero
                # length when it reported none): one time index for all of them
                phi = np.where(has, dg[:, k, 2], 0.0)
                arrows = np.stack([0.6 * np.column_stack([np.cos(th), np.sin(th)]),
                                   np.where(has[:, None], np.column_stack([np.cos(phi), np.sin(phi)]), 0.0),
                                   np.where(has[:, None], dg[:, k, :2], 0.0)],
                                  axis=1).reshape(-1, 2)
                self._send(f"/map/robots/{rid}", every, [
                    *rr.Points2D.columns(positions=xy),
                    *rr.Arrows2D.columns(origins=np.repeat(xy, 3, axis=0),
                                         vectors=arrows).partition([3] * n)])
                self._send(f"/series/speed/{rid}", every, rr.Scalars.columns(scalars=st[:, k, 3]))
                active = has & ~np.isnan(dg[:, k, 3])
                self._send(f"/series/orientation_error/{rid}", active,
                           rr.Scalars.columns(scalars=dg[active, k, 3]))
                if dg.shape[2] > 7:                   # the safety filter's two columns
                    code = dg[:, k, 6]
                    on = has & ~np.isnan(code)
                    self._send(f"/series/filter/{rid}", on, rr.Scalars.columns(scalars=code[on]))
                    near = on & (dg[:, k, 7] < 1e299)
                    self._send(f"/series/barrier/{rid}", near,
                               rr.Scalars.columns(scalars=dg[near, k, 7]))
            if self.edges:
                a = st[:, self._edge_i, :2]           # ticks x edges x 2
                b = st[:, self._edge_j, :2]
                err = np.hypot(a[..., 0] - b[..., 0], a[..., 1] - b[..., 1]) - self._edge_d
                self._send("/series/edge_error", every, rr.Scalars.columns(
                    scalars=err.reshape(-1)).partition([len(self.edges)] * n))
                u = np.minimum(1.0, np.abs(err) / 0.5).reshape(-1)
                colors = np.column_stack([(255 * u).astype(np.int64), (200 * (1 - u)).astype(np.int64),
                                          np.full(u.shape, 40)]).astype(np.uint8)
                strips = np.stack([a, b], axis=2).reshape(-1, 2, 2)
                self._send("/map/edges", every, rr.LineStrips2D.columns(
                    strips=strips, colors=colors).partition([len(self.edges)] * n))
            if self.with_w:
                some = dg[:, :, 5].max(axis=1) == 1.0
                lyap = np.where(dg[:, :, 5] == 1.0, dg[:, :, 4], 0.0).sum(axis=1)
                self._send("/series/lyapunov", some, rr.Scalars.columns(scalars=lyap[some]))
            self._trails(ticks, times, st)
        self._links(links)
        if flush:
            self.rec.flush(timeout_sec=10.0)

    def _links(self, links: dict[str, Any]) -> None:
        """{"j->i": rows x (tick, t_s, age_ms, dropped)}: one row per LINK_SERIES_EVERY
        ticks per receiving robot i, a value per incoming link (NaN where none came)."""
        by_robot: dict[int, dict[int, np.ndarray]] = {}
        for key, rows in links.items():
            j, i = map(int, key.split("->"))
            by_robot.setdefault(i, {})[j] = rows
        for i, rows_of in sorted(by_robot.items()):
            senders = self.senders.get(i, [])
            ticks = np.unique(np.concatenate([r[:, 0] for r in rows_of.values()]))
            age = np.full((len(ticks), len(senders)), np.nan)
            dropped = np.full((len(ticks), len(senders)), np.nan)
            for m, j in enumerate(senders):
                rows = rows_of.get(j)
                if rows is not None:
                    at = np.searchsorted(ticks, rows[:, 0])
                    age[at, m], dropped[at, m] = rows[:, 2], rows[:, 3]
            idx = [rr.TimeColumn("tick", sequence=ticks.astype(np.int64)),
                   rr.TimeColumn("sim_time", duration=ticks * self.sc["dt_s"])]
            n = [len(senders)] * len(ticks)
            self.rec.send_columns(f"/series/link/{i}/age_ms", indexes=idx,
                                  columns=rr.Scalars.columns(scalars=age.reshape(-1)).partition(n))
            self.rec.send_columns(f"/series/link/{i}/dropped", indexes=idx,
                                  columns=rr.Scalars.columns(scalars=dropped.reshape(-1)).partition(n))

    def _trails(self, ticks: np.ndarray, times: np.ndarray, st: np.ndarray) -> None:
        """One segment per robot every TRAIL_EVERY ticks, from its last trail point."""
        pick = np.flatnonzero(ticks % TRAIL_EVERY == 0)
        if not len(pick):
            return
        for k, rid in enumerate(self.ids):
            pts = st[pick, k, :2]
            prev = np.vstack([self.trail_end.get(rid, pts[0])[None, :], pts[:-1]])
            self.trail_end[rid] = pts[-1]
            self.rec.send_columns(f"/map/robots/{rid}/trail", indexes=[
                rr.TimeColumn("tick", sequence=ticks[pick]),
                rr.TimeColumn("sim_time", duration=times[pick])],
                columns=rr.LineStrips2D.columns(strips=np.stack([prev, pts], axis=1)))

    def close(self) -> None:
        self.rec.disconnect()
