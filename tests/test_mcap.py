"""run.mcap: a real run's file read back with a second, independent reader
(mcap-ros2-support's decoder; rosbags wrote it) holds every robot's pose at every tick
as trajectory.csv has it, the tf tree, the markers and the events; `zswarm export` writes
it again for a run, the same bytes; a directory without a run is refused in one line."""
import math
import os
import shutil

import pandas as pd
import pytest
from conftest import zswarm

pytest.importorskip("mcap_ros2")


def read(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        return [(channel.topic, schema.name, message.log_time, msg)
                for schema, channel, message, msg in reader.iter_decoded_messages()]


def test_every_pose_of_every_tick_reads_back_as_the_trajectory(paper_potential_run):
    _, out = paper_potential_run
    path = os.path.join(out, "run.mcap")
    assert os.path.exists(path)
    msgs = read(path)
    traj = pd.read_csv(os.path.join(out, "trajectory.csv"))
    dt_ns = 50_000_000
    odom = [(t, m) for topic, name, t, m in msgs if topic.endswith("/odom")]
    assert {name for topic, name, _, _ in msgs if topic.endswith("/odom")} == {"nav_msgs/msg/Odometry"}
    assert len(odom) == len(traj)
    got = {}
    for t, m in odom:
        rid = int(m.child_frame_id.removeprefix("robot"))
        tick = (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec) // dt_ns
        assert t == tick * dt_ns and m.header.frame_id == "map"
        q = m.pose.pose.orientation
        got[(tick, rid)] = (m.pose.pose.position.x, m.pose.pose.position.y, 2 * math.atan2(q.z, q.w),
                            m.twist.twist.linear.x, m.twist.twist.angular.z)
    for r in traj.itertuples():
        x, y, th, v, w = got[(r.tick, r.robot_id)]
        assert (x, y, v, w) == (r.x_m, r.y_m, r.v_mps, r.omega_radps)       # bit for bit
        assert abs(math.remainder(th - r.theta_rad, 2 * math.pi)) < 1e-12
    tf = [(t, m) for topic, _, t, m in msgs if topic == "/tf"]
    assert len(tf) == traj.tick.nunique()
    last_t, last = tf[-1]
    final = traj[traj.tick == traj.tick.max()].set_index("robot_id")
    for tr in last.transforms:
        rid = int(tr.child_frame_id.removeprefix("robot"))
        assert tr.header.frame_id == "map"
        assert (tr.transform.translation.x, tr.transform.translation.y) == (final.x_m[rid], final.y_m[rid])
    markers = [m for topic, name, _, m in msgs if topic == "/swarm/markers"]
    assert markers and {name for topic, name, _, _ in msgs if topic == "/swarm/markers"} == {
        "visualization_msgs/msg/MarkerArray"}
    spaces = {mk.ns: mk for mk in markers[0].markers}
    assert set(spaces) == {"obstacles", "target", "formation"}
    assert (spaces["target"].pose.position.x, spaces["target"].pose.position.y) == (25.0, 20.0)
    assert len(spaces["formation"].points) == 2 * 3                  # the triangle's 3 edges
    events = [m.data for topic, _, _, m in msgs if topic == "/swarm/events"]
    assert any(e.startswith("arrival at t=37.95") for e in events)


def test_export_writes_the_same_file_again_and_refuses_what_is_not_a_run(paper_potential_run, tmp_path):
    _, out = paper_potential_run
    copy = tmp_path / "run"
    shutil.copytree(out, copy, ignore=shutil.ignore_patterns("run.mcap", "credentials"))
    proc = zswarm("export", str(copy), "--format", "mcap")
    assert proc.returncode == 0, proc.stderr
    with open(copy / "run.mcap", "rb") as a, open(os.path.join(out, "run.mcap"), "rb") as b:
        assert a.read() == b.read()
    empty = tmp_path / "empty"
    empty.mkdir()
    bad = zswarm("export", str(empty))
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "scenario.toml" in bad.stderr
    assert not any(empty.iterdir())
