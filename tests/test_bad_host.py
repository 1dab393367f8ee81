"""One bad robot host cannot take the swarm down: a process of this test's own holds robot
1's credentials file (as a compromised host would) in a closed run of the paper's three
robots, robots 2 and 3 real processes of `zswarm agents`. Withholding its pose, or
flooding it 1,000 times a state, gets robot 1 lost with its cause; robots 2 and 3 are
never lost and go on (they used to be lost at tick 1, "no command for 10 s": a robot waited
for a withheld pose with no deadline, and a flood filled its pose queue and blocked its
receiving thread)."""
import json
import os
import queue
import subprocess
import sys
import time

import pytest
import zenoh

from tests.conftest import ROOT, SCENARIOS, load_summary
from tests.test_spoofing import rogue_config
from zswarm.protocol.keys import Keys
from zswarm.protocol.messages import Command, Pose, RobotState, decode, encode
from zswarm.protocol.session import free_tcp_endpoint

PAPER = os.path.join(SCENARIOS, "paper_potential.toml")
CLI = [sys.executable, "-m", "zswarm.cli"]
SET = ["--set", "max_time_s=8"]


def play_robot_1(tmp_path, poses_per_state, comebacks=0, sets=SET):
    """A closed run in which robot 1 answers every state with a command and puts
    ``poses_per_state`` poses (0: withholds them); once its states stop (it is lost), it
    declares its liveliness token again ``comebacks`` times. Returns the run's summary."""
    endpoint, out = free_tcp_endpoint(), tmp_path / "closed"
    world = subprocess.Popen([*CLI, "world", PAPER, "--listen", endpoint, "--out", str(out),
                              "--no-replay", *sets], cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    creds = out / "credentials"
    deadline = time.monotonic() + 60
    while not (creds / "robot-1.json").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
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
            pose, cmd = s.declare_publisher(keys.pose(1)), s.declare_publisher(keys.cmd(1))
            token = s.liveliness().declare_token(keys.alive_robot(1))
            deadline = time.monotonic() + 120
            while world.poll() is None and time.monotonic() < deadline:
                try:
                    st = decode(states.get(timeout=0.5), RobotState)
                except queue.Empty:
                    if answered < 30:               # not lost yet: the run has not begun
                        continue
                    for _ in range(comebacks):      # lost: it tries to come back, again and again
                        token.undeclare()
                        time.sleep(0.02)
                        token = s.liveliness().declare_token(keys.alive_robot(1))
                        time.sleep(0.02)
                    comebacks = 0
                    continue
                if st.final:
                    break
                data = encode(Pose(robot_id=1, tick=st.tick, t_s=st.t_s, x_m=st.x_m, y_m=st.y_m,
                                   theta_rad=st.theta_rad, v_mps=st.v_mps, omega_radps=st.omega_radps))
                for _ in range(poses_per_state):
                    pose.put(data)
                cmd.put(encode(Command(robot_id=1, tick=st.tick, alpha_mps2=0.0, beta_radps2=0.0,
                                       scenario_fp=st.scenario_fp)))
                answered += 1
            token.undeclare()
            sub.undeclare()
        _, world_err = world.communicate(timeout=120)
        agents.communicate(timeout=60)
    finally:
        for p in (world, agents):
            if p.poll() is None:
                p.kill()
    assert world.returncode == 0, world_err[-2000:]
    assert agents.returncode == 0
    return load_summary(str(out))


@pytest.mark.parametrize("poses,cause", [(0, "withheld-poses"), (1000, "pose-flood")])
def test_the_offender_is_lost_never_its_victims(tmp_path, poses, cause):
    s = play_robot_1(tmp_path, poses)
    assert s["status"] in ("arrived", "timeout")
    (lost,) = s["lost_robots"]                       # robot 1 alone
    assert lost["robot"] == 1 and lost["cause"] == cause, lost
    # found within the world's bounds: 2 s of answered states without a pose (40 ticks),
    # or 3 ticks over 8 poses
    assert lost["tick"] <= (41 if cause == "withheld-poses" else 4), lost
    final = {int(k): v for k, v in s["final_states"].items()}
    assert final[2]["x_m"] > 2.0 and final[3]["x_m"] > 2.0           # the others went on
    assert s["ticks"] == 160                                          # to the end: 8 s


def test_a_lost_robot_coming_back_again_and_again_is_counted_not_appended(tmp_path):
    """Its repeated liveliness tokens used to add an event each (the events, the log and
    the summary grew without bound): one event now, and a count."""
    s = play_robot_1(tmp_path, 0, comebacks=30, sets=["--set", "max_time_s=60",
                                                      "--set", "target.position_m=[1000,1000]"])
    (lost,) = s["lost_robots"]
    assert lost["robot"] == 1 and lost["cause"] == "withheld-poses"
    back = [e for e in s["events"] if "came back after it was lost" in e["text"]]
    assert len(back) == 1, back
    key = [k for k in s["rejected_messages"] if k.endswith("/alive/robot/1")]
    assert len(key) == 1 and 25 <= s["rejected_messages"][key[0]] <= 31, s["rejected_messages"]
