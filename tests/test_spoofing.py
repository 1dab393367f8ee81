"""Closed runs: a rogue session cannot command robot 2, without credentials or with
robot 1's; a second session with robot 1's own file is refused while robot 1 runs, and one
with robot 1's password in another session cannot even move robot 1."""
import json
import os
import time

import pytest
import zenoh

from zswarm.protocol.keys import Keys
from zswarm.protocol.messages import Command, Pose, encode
from zswarm.protocol.session import client_config
from tests.conftest import SCENARIOS, load_summary, running_swarm, zswarm

# a target far away: the run must outlast the rogue's two connection attempts
ARGS = ["--set", "max_time_s=150", "--set", "target.position_m=[80, 70]", "--no-figures",
        "--quiet"]


def rogue_config(endpoint, user=None, password=None, zid=None, timeout_ms=1500):
    """A client that gives up after ``timeout_ms`` (a refused one fails within it)."""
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
    # without credentials: the router refuses the session
    with pytest.raises(zenoh.ZError):
        zenoh.open(rogue_config(endpoint))
    # with robot 1's valid credentials: connected, but its puts on robot 2's key are dropped
    with open(os.path.join(out, "credentials", "robot-1.json")) as fh:
        bundle = json.load(fh)
    # robot 1's own file (its password and session id): the router admits one session
    # per id, and robot 1 is connected
    with pytest.raises(zenoh.ZError):
        zenoh.open(rogue_config(endpoint, "robot1", bundle["users"]["robot1"],
                                bundle["zids"]["robot1"]))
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
                    poses[rid].put(encode(Pose(robot_id=rid, tick=tick + 1, t_s=0.0, x_m=50.0,
                                               y_m=50.0, theta_rad=0.0, v_mps=0.0,
                                               omega_radps=0.0)))
                    sent += 2
            time.sleep(0.005)
    run.communicate(timeout=60)
    assert run.returncode == 0 and sent > 1000
    s = load_summary(out)
    assert s["closed"] is True
    assert not any("/cmd/" in k or "/pose/" in k for k in s["rejected_messages"])  # never got in
    # the audit trail: the rogue's session (robot 1's password, another session id) opened
    # and is named; the refused ones never opened (Zenoh reports nothing of them)
    ours = {z for z in json.load(open(os.path.join(out, "credentials", "world.json")))["zids"].values()}
    assert len(s["sessions"]["unknown_identity"]) == 1, s["sessions"]
    assert s["sessions"]["unknown_identity"][0] not in ours
    assert s["sessions"]["opened"] >= 5                # 3 robots, the launcher, the rogue
    with open(os.path.join(clean, "trajectory.csv"), "rb") as a, \
            open(os.path.join(out, "trajectory.csv"), "rb") as b:
        assert a.read() == b.read()                                 # never applied
