"""The run's rerun recording (``replay.rrd``), written only by the world's recorder process
(world.recorder), from the ticks and events the world sends it.

Timelines: ``tick`` (sequence) and ``sim_time`` (duration, seconds). Entities:

- ``/map/obstacles``, ``/map/target`` (static)
- ``/map/robots/<id>`` position (a circle of the robot's radius), ``.../heading`` arrow,
  ``.../force`` the resultant force F_i, ``.../phi`` the desired heading (unit arrow),
  ``.../trail`` the path so far (every ``TRAIL_EVERY`` ticks)
- ``/map/edges`` the desired formation edges, coloured green (exact) to red (>= 0.5 m off)
- ``/events`` text log: collisions, arrival, robot lost, rejected messages
- ``/series/orientation_error/<id>`` e_i (only while |F_i| is above the dead band),
  ``/series/edge_error/<i>-<j>``, ``/series/speed/<id>``, ``/series/lyapunov`` (the sum of
  the robots' shares of W, eq. 12), ``/series/link/<j>-><i>/age_ms`` and ``.../dropped``
  (the age of the pose robot i used from robot j, and the cumulative drops on that link)

Per-tick data is buffered by the world and sent in columns every ``flush_every_ticks``
ticks, then the file is flushed: never on a wall-clock timer, so equal runs give equal
files, and after a crash everything up to the last flush is readable.
"""
from __future__ import annotations


import numpy as np
import rerun as rr
import rerun.blueprint as rrb

APP_ID = "zswarm"
TRAIL_EVERY = 10
PALETTE = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
           (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]


def robot_color(k: int) -> tuple:
    return PALETTE[k % len(PALETTE)]


def blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(origin="/map", name="map"),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/series/orientation_error", name="orientation error e_i (rad)"),
                rrb.TimeSeriesView(origin="/series/edge_error", name="edge error (m)"),
                rrb.TimeSeriesView(origin="/series/speed", name="speed (m/s)"),
                rrb.TimeSeriesView(origin="/series/lyapunov", name="Lyapunov W"),
                rrb.TimeSeriesView(origin="/series/link", name="links: pose age (ms), drops"),
                rrb.TextLogView(origin="/events", name="events"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


class Replay:
    def __init__(self, sc: dict, path: str, recording_id: str) -> None:
        self.sc = sc
        self.recording_id = recording_id
        # no time-based batching: chunk boundaries then depend only on the ticks, so equal
        # runs give equal files (`rerun rrd compare`)
        self.rec = rr.RecordingStream(APP_ID, recording_id=recording_id,
                                      batcher_config=rr.ChunkBatcherConfig.NEVER())
        self.rec.save(path, default_blueprint=blueprint())
        self.ids = [r["id"] for r in sc["robots"]]
        self.radius = sc["robot"]["radius_m"]
        from protocol import formation
        self.edges = formation.edges(sc)
        index = {rid: k for k, rid in enumerate(self.ids)}
        self._edge_i = np.array([index[i] for i, _, _ in self.edges], dtype=np.int64)
        self._edge_j = np.array([index[j] for _, j, _ in self.edges], dtype=np.int64)
        self._edge_d = np.array([d for _, _, d in self.edges], dtype=float)
        self.trail: dict[int, list] = {rid: [] for rid in self.ids}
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
        for k, rid in enumerate(self.ids):
            self.rec.log(f"/series/speed/{rid}", rr.SeriesLines(colors=[robot_color(k)],
                                                               names=[f"robot {rid}"]), static=True)
            self.rec.log(f"/series/orientation_error/{rid}",
                         rr.SeriesPoints(colors=[robot_color(k)], names=[f"robot {rid}"],
                                         marker_sizes=[1.5]), static=True)

    def log_event(self, ev: dict) -> None:
        self.rec.set_time("tick", sequence=ev["tick"])
        self.rec.set_time("sim_time", duration=ev["t_s"])
        level = {"collision": "ERROR", "robot-lost": "WARN", "rejected": "WARN",
                 "late-command": "WARN"}.get(ev["kind"], "INFO")
        self.rec.log("/events", rr.TextLog(f"{ev['kind']}: {ev['text']}", level=level))

    def _send(self, entity: str, rows, columns) -> None:
        """One ``send_columns`` for the buffered ticks selected by the boolean ``rows``."""
        if not rows.any():
            return
        self.rec.send_columns(entity, indexes=[
            rr.TimeColumn("tick", sequence=self._ticks[rows]),
            rr.TimeColumn("sim_time", duration=self._times[rows])], columns=columns)

    def write(self, batch: tuple) -> None:
        """One batch of ticks (``world.recorder.TickBuffer.take``) into the file, then flush it."""
        ticks, times, st, dg, links = batch       # st: ticks x robots x 5, dg: x 6
        if len(ticks):
            self._ticks = np.asarray(ticks, dtype=np.int64)
            self._times = np.asarray(times, dtype=np.float64)
            every = np.ones(len(ticks), dtype=bool)
            n = len(ticks)
            for k, rid in enumerate(self.ids):
                col = robot_color(k)
                xy, th = st[:, k, :2], st[:, k, 2]
                has = dg[:, k, 5] == 1.0
                self._send(f"/map/robots/{rid}", every, rr.Points2D.columns(
                    positions=xy, radii=np.full(n, self.radius, dtype=np.float32),
                    colors=np.tile(col, (n, 1)), labels=[f"robot {rid}"] * n))
                self._send(f"/map/robots/{rid}/heading", every, rr.Arrows2D.columns(
                    origins=xy, vectors=0.6 * np.column_stack([np.cos(th), np.sin(th)]),
                    colors=np.tile(col, (n, 1))))
                self._send(f"/map/robots/{rid}/force", has, rr.Arrows2D.columns(
                    origins=xy[has], vectors=dg[has, k, :2], colors=np.tile((230, 60, 60), (int(has.sum()), 1))))
                phi = dg[has, k, 2]
                self._send(f"/map/robots/{rid}/phi", has, rr.Arrows2D.columns(
                    origins=xy[has], vectors=np.column_stack([np.cos(phi), np.sin(phi)]),
                    colors=np.tile((60, 60, 230), (int(has.sum()), 1))))
                self._send(f"/series/speed/{rid}", every, rr.Scalars.columns(scalars=st[:, k, 3]))
                active = has & ~np.isnan(dg[:, k, 3])
                self._send(f"/series/orientation_error/{rid}", active,
                           rr.Scalars.columns(scalars=dg[active, k, 3]))
            if self.edges:
                a = st[:, self._edge_i, :2]           # ticks x edges x 2
                b = st[:, self._edge_j, :2]
                err = np.hypot(a[..., 0] - b[..., 0], a[..., 1] - b[..., 1]) - self._edge_d
                for e, (i, j, _) in enumerate(self.edges):
                    self._send(f"/series/edge_error/{i}-{j}", every, rr.Scalars.columns(scalars=err[:, e]))
                u = np.minimum(1.0, np.abs(err) / 0.5).reshape(-1)
                colors = np.column_stack([(255 * u).astype(np.int64), (200 * (1 - u)).astype(np.int64),
                                          np.full(u.shape, 40)]).astype(np.uint8)
                strips = np.stack([a, b], axis=2).reshape(-1, 2, 2)
                self._send("/map/edges", every, rr.LineStrips2D.columns(
                    strips=strips, colors=colors).partition([len(self.edges)] * n))
            some = dg[:, :, 5].max(axis=1) == 1.0
            lyap = np.where(dg[:, :, 5] == 1.0, dg[:, :, 4], 0.0).sum(axis=1)
            self._send("/series/lyapunov", some, rr.Scalars.columns(scalars=lyap[some]))
            self._trails(ticks, times, st)
        for key, rows in links.items():           # rows x (tick, t_s, age_ms, dropped | NaN)
            ticks = rows[:, 0].astype(np.int64)
            times = rows[:, 1]
            idx = [rr.TimeColumn("tick", sequence=ticks), rr.TimeColumn("sim_time", duration=times)]
            self.rec.send_columns(f"/series/link/{key}/age_ms", indexes=idx,
                                  columns=rr.Scalars.columns(scalars=rows[:, 2]))
            drops = ~np.isnan(rows[:, 3])
            if drops.any():
                self.rec.send_columns(f"/series/link/{key}/dropped", indexes=[
                    rr.TimeColumn("tick", sequence=ticks[drops]),
                    rr.TimeColumn("sim_time", duration=times[drops])],
                    columns=rr.Scalars.columns(scalars=rows[drops, 3]))
        self.rec.flush(timeout_sec=10.0)

    def _trails(self, ticks, times, st) -> None:
        """Each robot's path so far, every TRAIL_EVERY ticks."""
        for m, tick in enumerate(ticks.tolist()):
            if tick % TRAIL_EVERY:
                continue
            self.rec.set_time("tick", sequence=tick)
            self.rec.set_time("sim_time", duration=float(times[m]))
            for k, rid in enumerate(self.ids):
                self.trail[rid].append((float(st[m, k, 0]), float(st[m, k, 1])))
                if len(self.trail[rid]) >= 2:
                    self.rec.log(f"/map/robots/{rid}/trail",
                                 rr.LineStrips2D(np.array(self.trail[rid]), colors=[robot_color(k)],
                                                 radii=[0.03]))

    def close(self) -> None:
        self.rec.disconnect()
