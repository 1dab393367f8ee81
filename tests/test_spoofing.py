"""Closed runs: a rogue session cannot command robot 2, without credentials or with
robot 1's; a second session with robot 1's own file is refused while robot 1 runs, and one
with robot 1's password in another session cannot even move robot 1."""
import json
import os
import time

import pytest
import zenoh

from tests.conftest import SCENARIOS, load_summary, running_swarm, zswarm
from zswarm.protocol.keys import Keys
from zswarm.protocol.kinematics import Kin
from zswarm.protocol.messages import Command, Pose, encode
from zswarm.protocol.session import client_config

# a target far away: the run must outlast the rogue's two connection attempts
ARGS = ["--set", "max_time_s=150", "--set", "target.position_m=[80, 70]", "--no-figures",
        "--quiet"]


def rogue_config(endpoint, user=None, password=None, zid=None, timeout_ms=1500):
    """A client that gives up after ``timeout_ms`` (a refused one fails within it; 0: after
    one attempt, which the router answers at once)."""
    conf = client_config([endpoint])
    if zid:
        conf.insert_json5("id", json.dumps(zid))
    conf.insert_json5("connect/timeout_ms", str(timeout_ms))
    conf.insert_json5("connect/exit_on_failure", "true")
    if user:
        conf.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
        conf.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    return conf


def test_rogue_cannot_command_robot_2(tmp_path):
    clean = str(tmp_path / "clean")
    assert zswarm("run", os.path.join(SCENARIOS, "paper_potential.toml"), "--out", clean,
                  *ARGS).returncode == 0
    out = str(tmp_path / "closed")
    run, endpoint, run_id = running_swarm(out, *ARGS)
    keys = Keys(run_id)
    # without credentials: the router refuses the session (one attempt, answered at once:
    # the run, some 2,300 ticks of about a millisecond, must outlast all three)
    with pytest.raises(zenoh.ZError):
        zenoh.open(rogue_config(endpoint, timeout_ms=0))
    # with robot 1's valid credentials: connected, but its puts on robot 2's key are dropped
    with open(os.path.join(out, "credentials", "robot-1.json")) as fh:
        bundle = json.load(fh)
    # robot 1's own file (its password and session id): the router admits one session
    # per id, and robot 1 is connected
    with pytest.raises(zenoh.ZError):
        zenoh.open(rogue_config(endpoint, "robot1", bundle["users"]["robot1"],
                                bundle["zids"]["robot1"], timeout_ms=0))
    sent = 0
    # the session that is let in (and can do nothing): time to connect on a loaded machine
    with zenoh.open(rogue_config(endpoint, "robot1", bundle["users"]["robot1"],
                                 timeout_ms=15000)) as rogue:
        pubs = {rid: rogue.declare_publisher(keys.cmd(rid)) for rid in (1, 2)}
        poses = {rid: rogue.declare_publisher(keys.pose(rid)) for rid in (1, 2)}
        deadline = time.monotonic() + 60
        while run.poll() is None and time.monotonic() < deadline:
            for tick in range(0, 1600, 2):    # ticks the run can be at: one would match
                for rid, pub in pubs.items():  # robot 2's key, and robot 1's own
                    pub.put(encode(Command(robot_id=rid, tick=tick, alpha_mps2=2.0, beta_radps2=6.0)))
                    poses[rid].put(encode(Pose(robot_id=rid, t_s=0.0, kin=Kin(
                        x_m=50.0, y_m=50.0, theta_rad=0.0, v_mps=0.0, omega_radps=0.0, tick=tick + 1))))
                    sent += 2
            time.sleep(0.005)
    run.communicate(timeout=60)
    assert run.returncode == 0 and sent > 1000
    s = load_summary(out)
    assert s["closed"] is True
    assert not any("/cmd/" in k or "/pose/" in k for k in s["rejected_messages"])  # never got in

    with open(os.path.join(clean, "trajectory.csv"), "rb") as a, \
            open(os.path.join(out, "trajectory.csv"), "rb") as b:
        assert a.read() == b.read()                                 # never applied


def test_a_session_of_no_identity_of_the_run_is_named_in_the_summary(tmp_path):
    """The audit trail Zenoh allows: a world waiting for its robots; a session with robot
    1's password under a session id of its own opens (the ACL lets it do nothing) and is
    named in summary sessions.unknown_identity; one with no credentials is refused and
    never opens, so nothing can name it (Zenoh reports nothing of it)."""
    import subprocess
    import sys

    from tests.conftest import ROOT
    from zswarm.protocol.session import free_tcp_endpoint
    endpoint = free_tcp_endpoint()
    out = tmp_path / "waiting"
    world = subprocess.Popen([sys.executable, "-m", "zswarm.cli", "world",
                              os.path.join(SCENARIOS, "paper_potential.toml"), "--listen", endpoint,
                              "--out", str(out), "--run-id", "audit", "--no-replay",
                              "--set", "runtime.ready_timeout_s=8"], cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    creds = out / "credentials" / "robot-1.json"
    deadline = time.monotonic() + 60
    while not creds.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    bundle = json.loads(creds.read_text())
    time.sleep(1.0)                                   # the world's router is up
    with pytest.raises(zenoh.ZError):
        zenoh.open(rogue_config(endpoint, timeout_ms=3000))
    stranger = "1234567890abcdef1234567890abcde1"
    with zenoh.open(rogue_config(endpoint, "robot1", bundle["users"]["robot1"], stranger,
                                 timeout_ms=15000)):
        time.sleep(0.5)
    world.communicate(timeout=120)
    s = load_summary(str(out))
    assert s["status"] == "failed" and "never joined" in s["reason"]
    assert s["sessions"]["unknown_identity"] == [stranger], s["sessions"]
    assert s["sessions"]["opened"] == 1 and s["sessions"]["closed"] == 1
