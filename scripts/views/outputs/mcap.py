"""run.mcap: a run for Foxglove and ROS 2 tools (``ros2 bag``), from its files.

ROS 2 message types encoded as CDR, log time = simulated time (tick x dt), frame ``map``:

- ``/robot<id>/odom``: ``nav_msgs/msg/Odometry`` per robot per tick (``child_frame_id``
  ``robot<id>``; pose x, y and the heading as a yaw quaternion; twist: v forward, omega);
- ``/tf``: ``tf2_msgs/msg/TFMessage`` per tick, map -> robot<id> for every robot;
- ``/swarm/markers``: ``visualization_msgs/msg/MarkerArray`` every MARKER_EVERY_TICKS
  ticks: obstacles (cylinders), the target (a sphere) and the desired formation edges
  (a line list between the robots' positions);
- ``/swarm/events``: ``std_msgs/msg/String``, each event of summary.json at its tick.

The messages are zswarm.protocol.ros2's (the live ROS 2 bridge sends the same). Libraries:
rosbags' typestore (ROS 2 Jazzy) gives the message classes, their definitions
(stored as each channel's schema, as ``ros2 bag`` writes them) and the CDR serializer;
``mcap`` writes the container (chunks, zstd, index). mcap-ros2-support's writer would do
both, but its serializer took 80 us a message here against rosbags' 18 (a 100-robot run
has hundreds of thousands of messages). The test reads the file back with
mcap-ros2-support's own decoder, a second implementation. Equal runs give equal files.
"""
from __future__ import annotations

import os

import numpy as np

from zswarm.protocol import formation, ros2
from zswarm.protocol import scenario as scn
from zswarm.protocol.config import obstacles_of
from zswarm.views.outputs import OutputError

MARKER_EVERY_TICKS = 10
TYPES = (ros2.ODOM, ros2.TF, ros2.MARKERS, ros2.STRING)


FILE = "run.mcap"
DESCRIPTION = "MCAP for Foxglove and ROS 2 tools (ros2 bag): odometry, tf, markers, events"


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
        raise OutputError(f"{run_dir}: no trajectory (not a run directory, or the run never started)")
    cols = {name: table.column(name).to_numpy() for name in table.column_names}
    order = np.lexsort((cols["robot_id"], cols["tick"]))
    return {k: v[order] for k, v in cols.items()}


def write(run_dir: str, path: str | None = None) -> str:
    """Write ``run_dir``'s run as MCAP (default ``run_dir/run.mcap``), whole or not at
    all (a temporary file, then a rename); returns its path."""
    import json

    from mcap.well_known import MessageEncoding, SchemaEncoding
    from mcap.writer import Writer
    try:
        sc = scn.load(os.path.join(run_dir, "scenario.toml"))
    except (OSError, scn.ScenarioError) as exc:
        raise OutputError(f"{run_dir}: no readable scenario.toml ({exc})") from None
    cols = _columns(run_dir)
    try:
        with open(os.path.join(run_dir, "summary.json"), encoding="utf-8") as fh:
            events = json.load(fh).get("events", [])
    except (OSError, ValueError):
        events = []
    msgs = ros2.Messages()
    ts = msgs.store
    obstacles = obstacles_of(sc)
    path = path or os.path.join(run_dir, FILE)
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
                put(markers, ns, msgs.markers(ns, obstacles, sc["target"]["position_m"], edges, xy), TYPES[2])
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
