"""The run live on ROS 2 (zswarm.world.ros2, ``zswarm run --ros2``), checked by a client
nobody here wrote: zenoh-ros2-sdk, on rmw_zenoh's wire, in a process of its own
(tests/ros2_client.py), with message definitions written from rosbags' typestore.

Through real processes: its subscriber gets every robot's odometry with the values of
trajectory.csv, its liveliness query finds the node /zswarm and its topics, and its
publisher sends a goal the run then reaches; the recorded goals give the same bytes
again, and a run with --ros2 gives the bytes of one without."""
import csv
import json
import os
import subprocess
import sys
import time

import pytest

from tests.conftest import ROOT, SCENARIOS, free_port, load_summary, zswarm
from tests.ros2_defs import write_definitions
from zswarm.protocol import ros2
from zswarm.protocol.config import Obstacle
from zswarm.protocol.keys import Ros2Keys
from zswarm.world.goals import Goal, GoalBook, GoalsError, check_goal, read_goals

TYPES = [ros2.ODOM, ros2.TF, ros2.MARKERS, ros2.STRING, ros2.CLOCK, ros2.POSE_STAMPED]
CLIENT = os.path.join(ROOT, "tests", "ros2_client.py")
# the stand-in for rmw_zenohd: a plain Zenoh router in a process of its own
ROUTER = """import json, sys, time, zenoh
conf = zenoh.Config()
conf.insert_json5("mode", '"router"')
conf.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{sys.argv[1]}"]))
conf.insert_json5("scouting/multicast/enabled", "false")
with zenoh.open(conf):
    print("up", flush=True)
    time.sleep(600)
"""


@pytest.fixture(scope="module")
def defs(tmp_path_factory):
    where = tmp_path_factory.mktemp("msg")
    write_definitions(str(where), TYPES)
    return str(where)


def start_client(defs, port, robots, out, *more):
    err = open(str(out) + ".log", "w")          # the sdk logs there (never a full pipe)
    proc = subprocess.Popen([sys.executable, CLIENT, "--port", str(port), "--defs", defs,
                             "--robots", ",".join(map(str, robots)), "--out", str(out), *more],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=err, text=True)
    err.close()
    line = proc.stdout.readline().strip()         # it subscribes once the bridge listens
    assert line == "started", open(str(out) + ".log").read()[-2000:]
    return proc


def finish_client(proc, out):
    try:
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, open(str(out) + ".log").read()[-2000:]
    with open(out, encoding="utf-8") as fh:
        return json.load(fh)


def trajectory(run_dir):
    with open(os.path.join(run_dir, "trajectory.csv"), newline="") as fh:
        return {(int(r["tick"]), int(r["robot_id"])): (float(r["x_m"]), float(r["y_m"]))
                for r in csv.DictReader(fh)}


# --- the wire, against the sdk's own builders ------------------------------------------
def test_keys_tokens_and_hashes_are_those_of_the_independent_client(defs):
    from zenoh_ros2_sdk.entity import EndpointEntity, EntityKind, NodeEntity
    from zenoh_ros2_sdk.keyexpr import (
        endpoint_liveliness_keyexpr,
        node_liveliness_keyexpr,
        topic_keyexpr,
    )
    from zenoh_ros2_sdk.message_registry import MessageRegistry
    from zenoh_ros2_sdk.qos import DEFAULT_QOS_PROFILE
    from zenoh_ros2_sdk.utils import get_type_hash, load_dependencies_recursive, ros2_to_dds_type
    registry = MessageRegistry(defs)
    for name in TYPES:           # the sdk hashes the .msg text; we ask rosbags
        with open(registry.get_msg_file_path(name)) as fh:
            text = fh.read()
        deps = load_dependencies_recursive(name, text, registry)
        assert get_type_hash(name, msg_definition=text, dependencies=deps) == ros2.type_hash(name)
    zid = "0123456789abcdef0123456789abcdef"
    keys = Ros2Keys(3, zid)
    h = ros2.type_hash(ros2.ODOM)
    dds = ros2_to_dds_type(ros2.ODOM)
    assert keys.topic("/robot7/odom", ros2.ODOM, h) == topic_keyexpr(3, "/robot7/odom", dds, h)
    node = NodeEntity(domain_id=3, session_id=zid, node_id=0, node_name="zswarm", namespace="/")
    assert keys.node_token() == node_liveliness_keyexpr(node)
    ep = EndpointEntity(node=node, entity_id=5, kind=EntityKind.PUBLISHER, name="/robot7/odom",
                        dds_type_name=dds, type_hash=h,
                        qos=DEFAULT_QOS_PROFILE.encode(), gid=b"\0" * 16)
    assert keys.endpoint_token(5, "MP", "/robot7/odom", ros2.ODOM, h) == endpoint_liveliness_keyexpr(ep)
    with pytest.raises(ValueError, match="0..232"):
        Ros2Keys(233, zid)


def test_the_attachment_reads_back_with_the_independent_client():
    from zenoh_ros2_sdk.attachment import Attachment
    gid = ros2.gid("abc", 4)
    raw = ros2.attachment(41, 1_700_000_000_123_456_789, gid)
    assert len(raw) == 33
    back = Attachment.from_bytes(raw)
    assert (back.sequence_id, back.timestamp_ns, back.gid) == (41, 1_700_000_000_123_456_789, gid)
    assert ros2.read_attachment(raw) == (41, 1_700_000_000_123_456_789, gid)
    with pytest.raises(ValueError, match="32 bytes"):
        ros2.read_attachment(raw[:-1])


def test_a_goal_decodes_or_is_refused_in_one_line():
    m = ros2.Messages()
    assert ros2.goal_xy(m.cdr(m.pose_stamped(0, 4.5, -2.25), ros2.POSE_STAMPED)) == (4.5, -2.25)
    with pytest.raises(ros2.GoalError, match="not a geometry_msgs/msg/PoseStamped"):
        ros2.goal_xy(b"\x00\x01garbage")
    with pytest.raises(ros2.GoalError, match="not finite"):
        ros2.goal_xy(m.cdr(m.pose_stamped(0, float("nan"), 1.0), ros2.POSE_STAMPED))
    disc = (Obstacle(center_m=(7.0, 9.0), radius_m=1.0),)
    assert check_goal(7.2, 9.1, disc, 1e6) == "goal (7.200, 9.100) is inside obstacle 0"
    assert check_goal(9.0, 9.0, disc, 1e6) is None


def test_goals_files_are_read_or_refused_naming_the_line(tmp_path):
    good = tmp_path / "g.csv"
    good.write_text("tick,x_m,y_m\n10,1.5,2.0\n40,3.0,-1.0\n")
    assert read_goals(str(good)) == (Goal(tick=10, x_m=1.5, y_m=2.0), Goal(tick=40, x_m=3.0, y_m=-1.0))
    for text, says in (("x,y\n", "the first line must be tick,x_m,y_m"),
                       ("tick,x_m,y_m\n10,1.5\n", "line 2: expected tick,x_m,y_m"),
                       ("tick,x_m,y_m\n10,1,2\n5,1,2\n", "ticks must not decrease"),
                       ("tick,x_m,y_m\n10,inf,2\n", "line 2: expected a tick >= 0 and finite")):
        bad = tmp_path / "bad.csv"
        bad.write_text(text)
        with pytest.raises(GoalsError, match=says):
            read_goals(str(bad))
    book = GoalBook(read_goals(str(good)))
    book.offer(9.0, 9.0)
    assert book.due(5) == [(9.0, 9.0)] and book.due(12) == [(1.5, 2.0)] and book.due(39) == []
    assert book.due(41) == [(3.0, -1.0)]
    assert [g.tick for g in book.applied] == [5, 12, 41]


def test_the_cli_refuses_what_cannot_work_in_one_line_and_creates_nothing(tmp_path):
    paper = os.path.join(SCENARIOS, "paper_potential.toml")
    inside = tmp_path / "inside.csv"
    inside.write_text("tick,x_m,y_m\n10,7.0,9.0\n")
    cases = [(["--ros2", "--ros2-goals", "--ros-connect", "tcp/127.0.0.1:1"],
              "--ros-connect in a closed run that takes goals: the rmw_zenohd there decides who may "
              "log in, not this run; give --ros-endpoint"),
             (["--ros-connect", "tcp/127.0.0.1:1"], "need --ros2"),
             (["--ros2", "--ros-endpoint", "tcp/127.0.0.1:1", "--ros-connect", "tcp/127.0.0.1:2"],
              "give one of them"),
             (["--ros2", "--ros-domain", "300"], "--ros-domain must be 0..232"),
             (["--goals", str(inside)],
              f"--goals {inside}: tick 10: goal (7.000, 9.000) is inside obstacle 0")]
    for k, (extra, says) in enumerate(cases):
        out = tmp_path / f"run{k}"
        proc = zswarm("run", paper, "--out", str(out), *extra, timeout=60)
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("zswarm: error: ") and says in lines[0], proc.stderr
        assert not out.exists()


# --- through real processes --------------------------------------------------------------
def test_ten_robots_live_on_ros2_equal_trajectory_and_bytes(tmp_path, defs):
    """--ros-connect to a router (the stand-in for rmw_zenohd: a plain Zenoh router) the
    client is already on: >= 95 % of the ticks on every /robot<id>/odom, each equal to
    trajectory.csv's row; the node and its topics discovered; the trajectory's bytes
    those of the run without --ros2 (the in-process run, which a distributed run equals)."""
    port = free_port()
    router = subprocess.Popen([sys.executable, "-c", ROUTER, str(port)], stdout=subprocess.PIPE, text=True)
    try:
        assert router.stdout.readline().strip() == "up"
        got_path = tmp_path / "client.json"
        client = start_client(defs, port, range(1, 11), got_path, "--seconds", "150")
        time.sleep(1.0)
        out = tmp_path / "live"
        proc = zswarm("run", os.path.join(SCENARIOS, "swarm_10.toml"), "--out", str(out), "--set",
                      "max_time_s=6", "--ros2", "--ros-connect", f"tcp/127.0.0.1:{port}",
                      "--no-figures", "--no-mcap", "--quiet", timeout=300)
        assert proc.returncode == 0, proc.stderr[-3000:]
        got = finish_client(client, got_path)
    finally:
        router.terminate()
        router.wait(10)
    rows = trajectory(out)
    ticks = sorted({t for t, _ in rows})
    assert len(ticks) == 120
    for rid in range(1, 11):
        msgs = got["odom"][str(rid)]
        assert len(msgs) >= 0.95 * len(ticks), (rid, len(msgs))
        for ns, x, y, child, frame in msgs:
            tick = round(ns / 50_000_000)
            assert ns == tick * 50_000_000 and (x, y) == rows[(tick, rid)]
            assert (child, frame) == (f"robot{rid}", "map")
    assert len(got["clock"]) >= 0.95 * len(ticks)
    assert any(n.endswith("/NN/%/%/zswarm") for n in got["nodes"]), got["nodes"]
    topics = dict((name, types) for name, types in got["topics"])
    for rid in range(1, 11):
        assert topics[f"/robot{rid}/odom"] == [ros2.ODOM]
    for name, kind in (("/tf", ros2.TF), ("/clock", ros2.CLOCK), ("/swarm/markers", ros2.MARKERS),
                       ("/swarm/events", ros2.STRING)):
        assert topics[name] == [kind]
    assert "/swarm/goal" not in topics                 # goals are off without --ros2-goals
    s = load_summary(out)
    assert s["ros2"]["ticks_sent"] == 120 and s["ros2"]["ticks_dropped"] == 0
    from zswarm import Simulation
    ref = tmp_path / "ref"
    Simulation(os.path.join(out, "scenario.toml"), str(ref)).run()
    assert (out / "trajectory.csv").read_bytes() == (ref / "trajectory.csv").read_bytes()


def test_a_goal_from_ros2_is_reached_and_the_recorded_goals_give_the_same_bytes(tmp_path, defs):
    """The bridge listening as ROS 2 tools' router; the client's publisher sends a goal
    mid-run: the world applies it at a tick boundary, the run arrives there with no
    contact, and `zswarm run --goals goals.csv` gives the same files' bytes."""
    port = free_port()
    got_path = tmp_path / "client.json"
    client = start_client(defs, port, [1, 2, 3], got_path, "--goal", "15,22", "--goal-after", "20",
                          "--seconds", "150")
    out = tmp_path / "live"
    proc = zswarm("run", os.path.join(SCENARIOS, "paper_potential.toml"), "--out", str(out), "--open",
                  "--ros2", "--ros-endpoint", f"tcp/127.0.0.1:{port}", "--ros2-goals",
                  "--no-figures", "--no-mcap", "--quiet", timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = finish_client(client, got_path)
    assert got["goal_sent"] is not None
    s = load_summary(out)
    assert s["status"] == "arrived" and s["collisions"] == []
    goals = [e for e in s["events"] if e["kind"] == "goal"]
    assert [e["text"] for e in goals] == ["target moved to (15.000, 22.000) m"]
    arrival = [e["tick"] for e in s["events"] if e["kind"] == "arrival"]
    assert len(arrival) == 1 and 0 < goals[0]["tick"] < arrival[0]
    rows = trajectory(out)
    last = max(t for t, _ in rows)
    cx = sum(rows[(last, r)][0] for r in (1, 2, 3)) / 3
    cy = sum(rows[(last, r)][1] for r in (1, 2, 3)) / 3
    assert abs(complex(cx - 15.0, cy - 22.0)) <= 0.3 + 0.05        # the target's tolerance, one tick on
    assert (out / "goals.csv").read_text() == f"tick,x_m,y_m\n{goals[0]['tick']},15.0,22.0\n"
    topics = dict((name, types) for name, types in got["topics"])
    assert topics["/swarm/goal"] == [ros2.POSE_STAMPED]
    again = tmp_path / "again"
    proc = zswarm("run", os.path.join(SCENARIOS, "paper_potential.toml"), "--out", str(again),
                  "--goals", str(out / "goals.csv"), "--no-figures", "--no-mcap", "--quiet", timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for name in ("trajectory.csv", "diagnostics.csv", "goals.csv"):
        assert (again / name).read_bytes() == (out / name).read_bytes(), name


def test_an_absent_rmw_zenohd_never_holds_the_run_and_a_taken_port_is_one_line(tmp_path):
    paper = os.path.join(SCENARIOS, "paper_potential.toml")
    out = tmp_path / "absent"
    proc = zswarm("run", paper, "--out", str(out), "--set", "max_time_s=3", "--ros2", "--ros-connect",
                  f"tcp/127.0.0.1:{free_port()}", "--no-figures", "--no-mcap", "--quiet", timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert load_summary(out)["status"] == "timeout" and len(trajectory(out)) == 3 * 60
    assert "no rmw_zenohd at tcp/127.0.0.1:" in (out / "logs" / "world.log").read_text()
    import socket
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        out = tmp_path / "taken"
        proc = zswarm("run", paper, "--out", str(out), "--set", "max_time_s=3", "--ros2", "--ros-endpoint",
                      f"tcp/127.0.0.1:{port}", "--no-figures", "--no-mcap", "--quiet", timeout=300)
    assert proc.returncode == 1
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("zswarm: error:")]
    assert len(errors) == 1 and f"the ROS 2 bridge could not start on tcp/127.0.0.1:{port}" in errors[0], \
        proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr


def test_a_closed_run_takes_goals_only_from_the_ros2_side_s_own_credentials(tmp_path, defs):
    """A closed run with --ros2-goals: its bridge admits only sessions that log in with
    credentials/ros2.env; a client without it gets nothing (and its goal is never
    applied), one with it sends the goal the run reaches. The swarm's router never takes
    that secret."""
    port = free_port()
    out = tmp_path / "closed"
    paper = os.path.join(SCENARIOS, "paper_potential.toml")
    run = subprocess.Popen([sys.executable, "-m", "zswarm.cli", "run", paper, "--out", str(out),
                            "--ros2", "--ros-endpoint", f"tcp/127.0.0.1:{port}", "--ros2-goals",
                            "--set", "target.position_m=[60,50]", "--no-figures", "--no-mcap", "--quiet"],
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    env_file = out / "credentials" / "ros2.env"
    deadline = time.monotonic() + 60
    while not env_file.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    line = env_file.read_text().strip()
    assert oct(env_file.stat().st_mode & 0o777) == "0o600"
    assert line.startswith("export ZENOH_CONFIG_OVERRIDE='") and line.endswith("'")
    override = line[len("export ZENOH_CONFIG_OVERRIDE='"):-1]
    world = json.loads((out / "credentials" / "world.json").read_text())
    assert "ros2" not in world["users"] and world["ros2"] in override
    stranger = start_client(defs, port, [1, 2, 3], tmp_path / "stranger.json", "--goal", "20,15",
                            "--goal-after", "0", "--seconds", "25")
    os.environ["ZENOH_CONFIG_OVERRIDE"] = override
    try:
        ours = start_client(defs, port, [1, 2, 3], tmp_path / "ours.json", "--goal", "15,22",
                            "--goal-after", "20", "--seconds", "150")
    finally:
        del os.environ["ZENOH_CONFIG_OVERRIDE"]
    _, err = run.communicate(timeout=300)
    assert run.returncode == 0, err[-3000:]
    got = finish_client(ours, tmp_path / "ours.json")
    stranger.send_signal(15)
    seen = finish_client(stranger, tmp_path / "stranger.json")
    assert all(len(v) == 0 for v in seen["odom"].values()) and seen["topics"] == []
    assert got["goal_sent"] is not None
    s = load_summary(out)
    assert s["status"] == "arrived" and s["collisions"] == []
    assert [e["text"] for e in s["events"] if e["kind"] == "goal"] == ["target moved to (15.000, 22.000) m"]
