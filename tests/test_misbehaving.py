"""A closed run's robot that keeps breaking the world's bounds is lost, and the run goes on.

Robot 1 here is this test's own Zenoh session with robot 1's file (its password and
session id: the only session the router lets publish on robot 1's keys). It plays robot 1
honestly (its pose, then a command, for every state) and besides sends five reports from
the far future a tick. Past ``Intake.REJECTED_LOST_AFTER`` of them the world declares it lost with the
reason; robots 2 and 3 (real processes of ``zswarm agents``) finish the run without it."""
import json
import os
import queue
import subprocess
import sys
import time

import zenoh

from tests.conftest import ROOT, SCENARIOS, load_summary
from tests.test_spoofing import rogue_config
from zswarm.protocol.keys import Keys
from zswarm.protocol.messages import Command, Pose, Report, RobotState, decode, encode
from zswarm.protocol.session import free_tcp_endpoint
from zswarm.world.intake import Intake

PAPER = os.path.join(SCENARIOS, "paper_potential.toml")
CLI = [sys.executable, "-m", "zswarm.cli"]
SET = ["--set", "max_time_s=12"]


class Robot1:
    """Robot 1's publishers and token, as the test's own session holds them."""

    def __init__(self, session, keys):
        self.session, self.keys = session, keys
        self.pose, self.cmd = session.declare_publisher(keys.pose(1)), session.declare_publisher(keys.cmd(1))
        self.report = session.declare_publisher(keys.report(1))
        self.token = session.liveliness().declare_token(keys.alive_robot(1))

    def pose_of(self, st):
        return encode(Pose(robot_id=1, t_s=st.t_s, kin=st.kin))

    def command(self, st):
        self.cmd.put(encode(Command(robot_id=1, tick=st.tick, alpha_mps2=0.0, beta_radps2=0.0,
                                    scenario_fp=st.scenario_fp)))


def closed_world(out, scenario, sets):
    """`zswarm world` of a closed run on a free port, once its credentials are written:
    (its process, its endpoint, the credentials folder)."""
    endpoint = free_tcp_endpoint()
    world = subprocess.Popen([*CLI, "world", scenario, "--listen", endpoint, "--out", str(out),
                              "--no-replay", *sets], cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    creds = out / "credentials"
    deadline = time.monotonic() + 60
    while not (creds / "robot-1.json").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    return world, endpoint, creds


def play_robot_1(out, sets, on_state, on_quiet=None):
    """A closed paper run whose robots 2 and 3 are `zswarm agents` and robot 1 is played
    by this process with robot 1's own file: ``on_state(robot, state)`` for each state it
    gets, ``on_quiet(robot, answered)`` when none came for 0.5 s. Returns (the world's
    stdout, the summary, the states answered)."""
    world, endpoint, creds = closed_world(out, PAPER, sets)
    bundle = json.loads((creds / "robot-1.json").read_text())
    keys = Keys(bundle["run_id"])
    agents = subprocess.Popen([*CLI, "agents", PAPER, "--robots", "2,3", "--connect", endpoint,
                               "--credentials", str(creds), *sets], cwd=ROOT,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    states: queue.Queue = queue.Queue()
    answered = 0
    try:
        conf = rogue_config(endpoint, "robot1", bundle["users"]["robot1"], bundle["zids"]["robot1"],
                            timeout_ms=20000)
        with zenoh.open(conf) as s:
            sub = s.declare_subscriber(keys.state(1), lambda smp: states.put(smp.payload.to_bytes()))
            robot = Robot1(s, keys)
            deadline = time.monotonic() + 120
            while world.poll() is None and time.monotonic() < deadline:
                try:
                    st = decode(states.get(timeout=0.5), RobotState)
                except queue.Empty:
                    if on_quiet is not None:
                        on_quiet(robot, answered)
                    continue
                if st.final:
                    break
                on_state(robot, st)
                answered += 1
            robot.token.undeclare()
            sub.undeclare()
        world_out, world_err = world.communicate(timeout=120)
        agents.communicate(timeout=60)
    finally:
        for p in (world, agents):
            if p.poll() is None:
                p.kill()
    assert world.returncode == 0, world_err[-2000:]
    assert agents.returncode == 0
    return world_out, load_summary(str(out)), answered


def test_a_robot_that_keeps_breaking_the_bounds_is_lost_and_the_run_goes_on(tmp_path):
    flood = Intake.REJECTED_LOST_AFTER + 20
    sent = [0]

    def honest_but_reports_from_the_future(robot, st):
        robot.pose.put(robot.pose_of(st))
        for _ in range(min(5, flood - sent[0])):     # reports no robot could have made
            robot.report.put(encode(Report(robot_id=1, tick=10**9 + sent[0])))
            sent[0] += 1
        robot.command(st)
    world_out, s, answered = play_robot_1(tmp_path / "closed", SET, honest_but_reports_from_the_future)
    assert s["status"] in ("arrived", "timeout")
    (lost,) = s["lost_robots"]
    assert lost["robot"] == 1 and lost["cause"] == "broke-bounds", lost
    # it played robot 1 until the 100th bad report (5 a tick), and got no state after
    per_tick = 5
    assert Intake.REJECTED_LOST_AFTER // per_tick - 3 <= answered <= lost["tick"] + 1, (answered, lost)
    # the count when the main thread took it: the 100th, or a few more that Zenoh's thread
    # refused meanwhile (a loaded host read 105)
    import re
    said = re.match(r"(\d+) of the messages on its keys broke the world's bounds", lost["reason"])
    assert "beyond the world's tick" in lost["reason"]
    counted = s["rejected_by_robot"]["1"]["report tick N beyond the world's tick N"]
    assert said and Intake.REJECTED_LOST_AFTER <= int(said.group(1)) <= counted, lost
    assert Intake.REJECTED_LOST_AFTER <= counted <= flood
    assert "robot 1 lost" in world_out
    final = {int(k): v for k, v in s["final_states"].items()}
    assert final[2]["x_m"] > 5.0 and final[3]["x_m"] > 5.0           # the others went on
