"""The run's rerun recording (``replay.rrd``), written by the world, the only writer.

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

Per-tick data is buffered and sent in columns every ``flush_every_ticks`` ticks, then the
file is flushed: never on a wall-clock timer, so equal runs give equal files, and after a
crash everything up to the last flush is readable.
"""
from __future__ import annotations

import math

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
        self.flush_every = sc["runtime"]["flush_every_ticks"]
        from protocol import formation
        self.edges = formation.edges(sc)
        self.buf: dict[str, list] = {}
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

    def _push(self, key: str, tick: int, t_s: float, value) -> None:
        self.buf.setdefault(key, []).append((tick, t_s, value))

    def log_tick(self, tick: int, t_s: float, core, state: np.ndarray, cmds: dict) -> None:
        """Buffer one tick: ``state`` is the state at ``tick``; ``cmds`` its commands."""
        index = {rid: k for k, rid in enumerate(self.ids)}
        w_total = 0.0
        for k, rid in enumerate(self.ids):
            x, y, th, v, _ = map(float, state[k])
            self._push(f"pos/{rid}", tick, t_s, (x, y))
            self._push(f"head/{rid}", tick, t_s, (x, y, 0.6 * math.cos(th), 0.6 * math.sin(th)))
            self._push(f"speed/{rid}", tick, t_s, v)
            cmd = cmds.get(rid)
            if cmd is not None:
                self._push(f"force/{rid}", tick, t_s, (x, y, cmd.force_x, cmd.force_y))
                self._push(f"phi/{rid}", tick, t_s, (x, y, math.cos(cmd.phi_rad), math.sin(cmd.phi_rad)))
                if cmd.active:
                    self._push(f"e/{rid}", tick, t_s, cmd.e_rad)
                w_total += cmd.lyapunov_share
                for n, j in enumerate(cmd.link_from[:len(cmd.link_age_ms)]):
                    self._push(f"link/{j}->{rid}/age_ms", tick, t_s, cmd.link_age_ms[n])
                    if n < len(cmd.link_dropped):
                        self._push(f"link/{j}->{rid}/dropped", tick, t_s, float(cmd.link_dropped[n]))
            if tick % TRAIL_EVERY == 0:
                self.trail[rid].append((x, y))
        if cmds:
            self._push("lyapunov", tick, t_s, w_total)
        strips, colors = [], []
        for i, j, d in self.edges:
            a, b = state[index[i], :2], state[index[j], :2]
            err = float(np.hypot(*(a - b))) - d
            self._push(f"edge/{i}-{j}", tick, t_s, err)
            u = min(1.0, abs(err) / 0.5)
            strips.append([a.tolist(), b.tolist()])
            colors.append((int(255 * u), int(200 * (1 - u)), 40))
        self._push("edges", tick, t_s, (strips, colors))
        if tick % TRAIL_EVERY == 0:
            self.rec.set_time("tick", sequence=tick)
            self.rec.set_time("sim_time", duration=t_s)
            for k, rid in enumerate(self.ids):
                if len(self.trail[rid]) >= 2:
                    self.rec.log(f"/map/robots/{rid}/trail",
                                 rr.LineStrips2D([self.trail[rid]], colors=[robot_color(k)], radii=[0.03]))
        if (tick + 1) % self.flush_every == 0:
            self.flush()

    def log_event(self, ev: dict) -> None:
        self.rec.set_time("tick", sequence=ev["tick"])
        self.rec.set_time("sim_time", duration=ev["t_s"])
        level = {"collision": "ERROR", "robot-lost": "WARN", "rejected": "WARN",
                 "late-command": "WARN"}.get(ev["kind"], "INFO")
        self.rec.log("/events", rr.TextLog(f"{ev['kind']}: {ev['text']}", level=level))

    def _cols(self, entity: str, key: str, make) -> None:
        rows = self.buf.pop(key, None)
        if not rows:
            return
        ticks = np.array([r[0] for r in rows], dtype=np.int64)
        times = np.array([r[1] for r in rows], dtype=np.float64)
        self.rec.send_columns(entity, indexes=[rr.TimeColumn("tick", sequence=ticks),
                                               rr.TimeColumn("sim_time", duration=times)],
                              columns=make([r[2] for r in rows]))

    def flush(self) -> None:
        for k, rid in enumerate(self.ids):
            col = robot_color(k)
            n = lambda vals: len(vals)
            self._cols(f"/map/robots/{rid}", f"pos/{rid}", lambda vals, col=col, rid=rid: rr.Points2D.columns(
                positions=np.array(vals), radii=np.full(n(vals), self.radius, dtype=np.float32),
                colors=np.tile(col, (n(vals), 1)), labels=[f"robot {rid}"] * n(vals)))
            for name, key, colr in (("heading", "head", col), ("force", "force", (230, 60, 60)),
                                    ("phi", "phi", (60, 60, 230))):
                self._cols(f"/map/robots/{rid}/{name}", f"{key}/{rid}", lambda vals, c=colr: rr.Arrows2D.columns(
                    origins=np.array(vals)[:, :2], vectors=np.array(vals)[:, 2:],
                    colors=np.tile(c, (len(vals), 1))))
            self._cols(f"/series/speed/{rid}", f"speed/{rid}",
                       lambda vals: rr.Scalars.columns(scalars=np.array(vals)))
            self._cols(f"/series/orientation_error/{rid}", f"e/{rid}",
                       lambda vals: rr.Scalars.columns(scalars=np.array(vals)))
        for i, j, _ in self.edges:
            self._cols(f"/series/edge_error/{i}-{j}", f"edge/{i}-{j}",
                       lambda vals: rr.Scalars.columns(scalars=np.array(vals)))
        for key in [k for k in self.buf if k.startswith("link/")]:
            self._cols(f"/series/{key}", key, lambda vals: rr.Scalars.columns(scalars=np.array(vals)))
        self._cols("/series/lyapunov", "lyapunov", lambda vals: rr.Scalars.columns(scalars=np.array(vals)))
        self._cols("/map/edges", "edges", lambda vals: rr.LineStrips2D.columns(
            strips=[s for strips, _ in vals for s in strips],
            colors=[c for _, cols in vals for c in cols]).partition([len(s) for s, _ in vals]))
        self.rec.flush(timeout_sec=10.0)

    def close(self, core) -> None:
        self.flush()
        self.rec.disconnect()
