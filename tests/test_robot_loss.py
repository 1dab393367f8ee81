"""Robots that die or hang mid-run, for real (SIGKILL, SIGSTOP), and a lost leader."""
import os
import signal
import subprocess
import sys
import time

from tests.conftest import ROOT, SCENARIOS, load_summary
from tests.test_interrupt import robot_pid, wait_for_ticks


def start(out, scenario, *extra):
    return subprocess.Popen([sys.executable, "-m", "zswarm.cli", "run",
                             os.path.join(SCENARIOS, scenario), "--out", out, "--no-figures",
                             "--quiet", *extra], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def signal_robot_mid_run(out, scenario, robot, sig, after_ticks, extra=()):
    """Start a run (``extra``: more arguments of ``zswarm run``), let it pass
    ``after_ticks``, send ``sig`` to one robot's process; returns (the run's process, the
    robot's pid, when the signal went)."""
    proc = start(out, scenario, *extra)
    wait_for_ticks(out, after_ticks)
    pid = robot_pid(out, robot)
    os.kill(pid, sig)
    return proc, pid, time.time()


def test_killed_robot_is_lost_and_the_rest_complete(tmp_path):
    out = str(tmp_path / "kill")
    proc, _, t_kill = signal_robot_mid_run(out, "paper_potential.toml", 2, signal.SIGKILL, 120)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    s = load_summary(out)
    assert [r["robot"] for r in s["lost_robots"]] == [2]
    lost = s["lost_robots"][0]
    assert lost["detected_unix_s"] - t_kill < 0.5          # goal 0.1 s, 5x looser
    assert lost["tick"] >= 120 and "liveliness" in lost["reason"]
    assert any(e["kind"] == "robot-lost" and e["robots"] == [2] for e in s["events"])
    assert s["status"] == "arrived"
    assert set(s["edge_lengths_final_m"]) == {"1-3"}         # its edges dropped
    assert abs(s["edge_lengths_final_m"]["1-3"] - 3.0) < 0.1
    assert abs(s["final_states"]["2"]["v_mps"]) < 1e-9      # braked to rest
    assert s["processes"]["robot-2"]["exit_code"] == -signal.SIGKILL
    assert "robot 2 lost" in stdout


def test_hung_robot_is_lost_and_not_readmitted(tmp_path):
    out = str(tmp_path / "hang")
    proc, pid, t_stop = signal_robot_mid_run(out, "paper_potential.toml", 3, signal.SIGSTOP, 120)
    try:
        deadline = time.time() + 15
        while time.time() < deadline:
            if os.path.exists(os.path.join(out, "logs", "world.log")):
                with open(os.path.join(out, "logs", "world.log")) as fh:
                    if "robot 3 lost" in fh.read():
                        break
            time.sleep(0.02)
        time.sleep(0.3)
    finally:
        os.kill(pid, signal.SIGCONT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    s = load_summary(out)
    lost = s["lost_robots"]
    assert [r["robot"] for r in lost] == [3]
    assert lost[0]["detected_unix_s"] - t_stop < 7.5        # goal 1.5 s, 5x looser
    assert s["status"] == "arrived"
    texts = [e["text"] for e in s["events"] if e["kind"] == "robot-lost"]
    assert len(texts) == 1 and "not re-admitted" in texts[0]
    # after SIGCONT no command of robot 3 was ever applied: from the loss on it only brakes
    from zswarm.world.record import read_trajectory
    rows = [r for r in read_trajectory(os.path.join(out, "trajectory.csv"))
            if r["robot_id"] == 3 and r["tick"] >= lost[0]["tick"]]
    assert rows and all(r["alpha"] * r["v_mps"] <= 0 for r in rows)
    assert abs(s["final_states"]["3"]["v_mps"]) < 1e-9


def test_lost_leader_is_replaced_and_the_formation_still_arrives(tmp_path):
    out = str(tmp_path / "leader")
    # past the obstacle, formation formed. With zswarm's default swirl: the paper's gains
    # (no swirl) trap robot 3 behind the dead leader's body when the loss lands in ticks
    # 438-468 (tests/test_loss_band.py), and under load the kill lands anywhere in 401-540
    proc, _, _ = signal_robot_mid_run(out, "paper_leader_follower.toml", 1, signal.SIGKILL, 400,
                                      extra=("--set", "gains.obstacle_swirl=1.0"))
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    s = load_summary(out)
    changes = [e for e in s["events"] if e["kind"] == "leader-change"]
    assert len(changes) == 1 and changes[0]["robots"] == [2]
    assert s["status"] == "arrived", s["reason"]
    lead = s["final_states"]["2"]
    assert ((lead["x_m"] - 20) ** 2 + (lead["y_m"] - 16) ** 2) ** 0.5 <= 0.3
    e3 = s["lphi_error_final"]["3"]
    assert e3["l_error_m"] < 0.1 and e3["phi_error_rad"] < 0.1
    assert s["collisions"] == [] or all(1 in c["robots"] for c in s["collisions"])
