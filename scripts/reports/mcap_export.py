"""run.mcap: a run for Foxglove and ROS 2 tools (``ros2 bag``), from its files.

ROS 2 message types encoded as CDR, log time = simulated time (tick x dt), frame ``map``:

- ``/robot<id>/odom``: ``nav_msgs/msg/Odometry`` per robot per tick (``child_frame_id``
  ``robot<id>``; pose x, y and the heading as a yaw quaternion; twist: v forward, omega);
- ``/tf``: ``tf2_msgs/msg/TFMessage`` per tick, map -> robot<id> for every robot;
- ``/swarm/markers``: ``visualization_msgs/msg/MarkerArray`` every MARKER_EVERY_TICKS
  ticks: obstacles (cylinders), the target (a sphere) and the desired formation edges
  (a line list between the robots' positions);
- ``/swarm/events``: ``std_msgs/msg/String``, each event of summary.json at its tick.

Libraries: rosbags' typestore (ROS 2 Jazzy) gives the message classes, their definitions
(stored as each channel's schema, as ``ros2 bag`` writes them) and the CDR serializer;
``mcap`` writes the container (chunks, zstd, index). mcap-ros2-support's writer would do
both, but its serializer took 80 us a message here against rosbags' 18 (a 100-robot run
has hundreds of thousands of messages). The test reads the file back with
mcap-ros2-support's own decoder, a second implementation. Equal runs give equal files.
"""
from __future__ import annotations

import math
import os

import numpy as np

from zswarm.protocol import formation
from zswarm.protocol import scenario as scn

MARKER_EVERY_TICKS = 10
FRAME = "map"
TYPES = ("nav_msgs/msg/Odometry", "tf2_msgs/msg/TFMessage",
         "visualization_msgs/msg/MarkerArray", "std_msgs/msg/String")


class ExportError(RuntimeError):
    """A run directory that cannot be exported (named in the message)."""


def _typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def _columns(run_dir: str) -> dict[str, np.ndarray]:
    """trajectory's columns as arrays, sorted by (tick, robot_id)."""
    import pyarrow.parquet as pq
    from pyarrow import csv as pacsv
    parquet, csv_path = os.path.join(run_dir, "trajectory.parquet"), os.path.join(run_dir, "trajectory.csv")
    if os.path.exists(parquet):
        table = pq.read_table(parquet)
    elif os.path.exists(csv_path) and os.path.getsize(csv_path):
        table = pacsv.read_csv(csv_path)
    else:
        raise ExportError(f"{run_dir}: no trajectory (not a run directory, or the run never started)")
    cols = {name: table.column(name).to_numpy() for name in table.column_names}
    order = np.lexsort((cols["robot_id"], cols["tick"]))
    return {k: v[order] for k, v in cols.items()}


class Messages:
    """The run's ROS 2 messages, built with rosbags' classes."""

    def __init__(self, ts) -> None:
        t = ts.types
        self.ts = t
        self.zero36 = np.zeros(36, dtype=np.float64)

    def stamp(self, ns: int):
        return self.ts["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def header(self, ns: int):
        return self.ts["std_msgs/msg/Header"](stamp=self.stamp(ns), frame_id=FRAME)

    def point(self, x: float, y: float, z: float = 0.0):
        return self.ts["geometry_msgs/msg/Point"](x=x, y=y, z=z)

    def yaw(self, theta_rad: float):
        return self.ts["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(theta_rad / 2),
                                                       w=math.cos(theta_rad / 2))

    def vec(self, x: float, y: float, z: float):
        return self.ts["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)

    def odometry(self, ns: int, rid: int, x: float, y: float, th: float, v: float, w: float):
        t = self.ts
        pose = t["geometry_msgs/msg/PoseWithCovariance"](
            pose=t["geometry_msgs/msg/Pose"](position=self.point(x, y), orientation=self.yaw(th)),
            covariance=self.zero36)
        twist = t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t["geometry_msgs/msg/Twist"](linear=self.vec(v, 0.0, 0.0), angular=self.vec(0.0, 0.0, w)),
            covariance=self.zero36)
        return t["nav_msgs/msg/Odometry"](header=self.header(ns), child_frame_id=f"robot{rid}",
                                          pose=pose, twist=twist)

    def tf(self, ns: int, rows) -> object:
        t = self.ts
        return t["tf2_msgs/msg/TFMessage"](transforms=[
            t["geometry_msgs/msg/TransformStamped"](
                header=self.header(ns), child_frame_id=f"robot{rid}",
                transform=t["geometry_msgs/msg/Transform"](translation=self.vec(x, y, 0.0),
                                                           rotation=self.yaw(th)))
            for rid, x, y, th in rows])

    def marker(self, ns: int, *, space: str, mid: int, kind: int, xyz=(0.0, 0.0, 0.0),
               scale=(1.0, 1.0, 1.0), rgba=(1.0, 1.0, 1.0, 1.0), points=()):
        t = self.ts
        m = t["visualization_msgs/msg/Marker"]
        return m(header=self.header(ns), ns=space, id=mid, type=kind, action=m.ADD,
                 pose=t["geometry_msgs/msg/Pose"](position=self.point(*xyz), orientation=self.yaw(0.0)),
                 scale=self.vec(*scale),
                 color=t["std_msgs/msg/ColorRGBA"](r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]),
                 lifetime=t["builtin_interfaces/msg/Duration"](sec=0, nanosec=0), frame_locked=False,
                 points=[self.point(px, py) for px, py in points], colors=[], texture_resource="",
                 texture=t["sensor_msgs/msg/CompressedImage"](header=self.header(ns), format="",
                                                              data=np.zeros(0, dtype=np.uint8)),
                 uv_coordinates=[], text="", mesh_resource="",
                 mesh_file=t["visualization_msgs/msg/MeshFile"](filename="",
                                                                data=np.zeros(0, dtype=np.uint8)),
                 mesh_use_embedded_materials=False)

    def markers(self, ns: int, sc: dict, edges, xy: dict):
        m = self.ts["visualization_msgs/msg/Marker"]
        out = [self.marker(ns, space="obstacles", mid=k, kind=m.CYLINDER, xyz=(*o["center_m"], 0.25),
                           scale=(2 * o["radius_m"], 2 * o["radius_m"], 0.5), rgba=(0.4, 0.4, 0.4, 0.8))
               for k, o in enumerate(sc["obstacles"])]
        out.append(self.marker(ns, space="target", mid=0, kind=m.SPHERE,
                               xyz=(*sc["target"]["position_m"], 0.0),
                               scale=(0.6, 0.6, 0.6), rgba=(0.86, 0.08, 0.24, 1.0)))
        pts = [p for i, j, _ in edges if i in xy and j in xy for p in (xy[i], xy[j])]
        out.append(self.marker(ns, space="formation", mid=0, kind=m.LINE_LIST, scale=(0.03, 0.0, 0.0),
                               rgba=(0.2, 0.2, 0.2, 0.7), points=pts))
        return self.ts["visualization_msgs/msg/MarkerArray"](markers=out)

    def text(self, data: str):
        return self.ts["std_msgs/msg/String"](data=data)


def write_mcap(run_dir: str, path: str | None = None) -> str:
    """Write ``run_dir``'s run as MCAP (default ``run_dir/run.mcap``), whole or not at
    all (a temporary file, then a rename); returns its path."""
    import json

    from mcap.well_known import MessageEncoding, SchemaEncoding
    from mcap.writer import Writer
    try:
        sc = scn.load(os.path.join(run_dir, "scenario.toml"))
    except (OSError, scn.ScenarioError) as exc:
        raise ExportError(f"{run_dir}: no readable scenario.toml ({exc})") from None
    cols = _columns(run_dir)
    try:
        with open(os.path.join(run_dir, "summary.json"), encoding="utf-8") as fh:
            events = json.load(fh).get("events", [])
    except (OSError, ValueError):
        events = []
    ts = _typestore()
    msgs = Messages(ts)
    path = path or os.path.join(run_dir, "run.mcap")
    tmp = path + ".tmp"
    dt_ns = round(sc["dt_s"] * 1e9)
    ids = sorted({int(r) for r in cols["robot_id"]})
    edges = formation.edges(sc)
    by_tick: dict[int, list[str]] = {}
    for ev in events:
        by_tick.setdefault(int(ev.get("tick", 0)), []).append(str(ev.get("text", ev.get("kind", ""))))
    with open(tmp, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2", library="zswarm")
        schema = {name: w.register_schema(name=name, encoding=SchemaEncoding.ROS2,
                                          data=ts.generate_msgdef(name, ros_version=2)[0].encode())
                  for name in TYPES}

        def channel(topic: str, name: str) -> int:
            return w.register_channel(topic=topic, message_encoding=MessageEncoding.CDR,
                                      schema_id=schema[name])
        odom = {rid: channel(f"/robot{rid}/odom", TYPES[0]) for rid in ids}
        tf, markers = channel("/tf", TYPES[1]), channel("/swarm/markers", TYPES[2])
        ev_ch = channel("/swarm/events", TYPES[3])
        seq: dict[int, int] = {}

        def put(ch: int, ns: int, msg, name: str) -> None:
            seq[ch] = seq.get(ch, -1) + 1
            w.add_message(channel_id=ch, log_time=ns, publish_time=ns, sequence=seq[ch],
                          data=ts.serialize_cdr(msg, name))
        tick, rid = cols["tick"], cols["robot_id"]
        x, y, th, v, om = (cols[k].tolist() for k in ("x_m", "y_m", "theta_rad", "v_mps", "omega_radps"))
        bounds = np.flatnonzero(np.diff(tick)) + 1
        for lo, hi in zip(np.r_[0, bounds].tolist(), np.r_[bounds, len(tick)].tolist(), strict=True):
            k = int(tick[lo])
            ns = k * dt_ns
            rows = [(int(rid[n]), x[n], y[n], th[n]) for n in range(lo, hi)]
            for n in range(lo, hi):
                r = int(rid[n])
                put(odom[r], ns, msgs.odometry(ns, r, x[n], y[n], th[n], v[n], om[n]), TYPES[0])
            put(tf, ns, msgs.tf(ns, rows), TYPES[1])
            if k % MARKER_EVERY_TICKS == 0:
                xy = {r: (px, py) for r, px, py, _ in rows}
                put(markers, ns, msgs.markers(ns, sc, edges, xy), TYPES[2])
            for text in by_tick.pop(k, ()):
                put(ev_ch, ns, msgs.text(text), TYPES[3])
        last = int(tick[-1]) if len(tick) else 0
        for k in sorted(by_tick):                    # events after the last row (the end)
            for text in by_tick[k]:
                put(ev_ch, max(k, last) * dt_ns, msgs.text(text), TYPES[3])
        w.finish()
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path
