"""One bad robot host cannot take the swarm down: a process of this test's own holds robot
1's credentials file (as a compromised host would) in a closed run of the paper's three
robots, robots 2 and 3 real processes of `zswarm agents`. Withholding its pose, or
flooding it 1,000 times a state, gets robot 1 lost with its cause; robots 2 and 3 are
never lost and go on (they used to be lost at tick 1, "no command for 10 s": a robot waited
for a withheld pose with no deadline, and a flood filled its pose queue and blocked its
receiving thread)."""
import time

import pytest

from tests.test_misbehaving import play_robot_1

SET = ["--set", "max_time_s=8"]


def misbehave(tmp_path, poses_per_state, comebacks=0, sets=SET):
    """Robot 1 answers every state with a command and puts ``poses_per_state`` poses (0:
    withholds them); once its states stop (it is lost), it declares its liveliness token
    again ``comebacks`` times. Returns the run's summary."""
    def on_state(robot, st):
        data = robot.pose_of(st)
        for _ in range(poses_per_state):
            robot.pose.put(data)
        robot.command(st)
    left = [comebacks]

    def on_quiet(robot, answered):
        if answered < 30:                   # not lost yet: the run has not begun
            return
        for _ in range(left[0]):            # lost: it tries to come back, again and again
            robot.token.undeclare()
            time.sleep(0.1)
            robot.token = robot.session.liveliness().declare_token(robot.keys.alive_robot(1))
            time.sleep(0.1)
        left[0] = 0
    _, summary, _ = play_robot_1(tmp_path / "closed", sets, on_state, on_quiet)
    return summary


@pytest.mark.parametrize("poses,cause", [(0, "withheld-poses"), (1000, "pose-flood")])
def test_the_offender_is_lost_never_its_victims(tmp_path, poses, cause):
    s = misbehave(tmp_path, poses)
    assert s["status"] in ("arrived", "timeout")
    (lost,) = s["lost_robots"]                       # robot 1 alone
    assert lost["robot"] == 1 and lost["cause"] == cause, lost
    # found within the world's bounds: 2 s of answered states without a pose (40 ticks),
    # or 3 ticks over 8 poses
    assert lost["tick"] <= (41 if cause == "withheld-poses" else 4), lost
    final = {int(k): v for k, v in s["final_states"].items()}
    assert final[2]["x_m"] > 2.0 and final[3]["x_m"] > 2.0           # the others went on
    assert s["ticks"] == 160                                          # to the end: 8 s


def test_a_flood_that_goes_on_after_its_loss_leaves_its_victims_memory_as_a_clean_run(tmp_path):
    """The target: robot 1 puts 1,000 poses per state, and from its first state on a
    thread of its own puts them as fast as it can until the run ends (its loss stops its
    states, not its flood). Robots 2 and 3 are never lost, and their peak resident memory
    (each robot's own, in its reports) stays within 20 MB of theirs in a clean run of the
    same scenario."""
    import threading

    from tests.test_misbehaving import play_robot_1
    sets = SET                                   # 8 s: 160 ticks
    clean = misbehave(tmp_path / "clean", 1, sets=sets)
    put, done = [0], threading.Event()

    def flood_on(robot, data):
        import zenoh
        try:
            while not done.is_set():
                for _ in range(1000):
                    robot.pose.put(data)
                put[0] += 1000
        except zenoh.ZError:                   # its session closed at the run's end
            pass

    def flood(robot, st):
        data = robot.pose_of(st)
        if put[0] == 0:
            threading.Thread(target=flood_on, args=(robot, data), daemon=True).start()
        for _ in range(1000):
            robot.pose.put(data)
        robot.command(st)
    try:
        _, flooded, _ = play_robot_1(tmp_path / "flooded" / "closed", sets, flood)
    finally:
        done.set()
    assert put[0] >= 100_000, put
    (lost,) = flooded["lost_robots"]
    assert lost["robot"] == 1 and lost["cause"] == "pose-flood", lost     # while a tick waited
    assert flooded["ticks"] == clean["ticks"] == 160
    for rid in ("2", "3"):
        base, under = clean["robots_rss_peak_mb"][rid], flooded["robots_rss_peak_mb"][rid]
        assert base > 20 and under - base <= 20.0, (rid, base, under)


def test_a_lost_robot_coming_back_again_and_again_is_counted_not_appended(tmp_path):
    """Its repeated liveliness tokens used to add an event each (the events, the log and
    the summary grew without bound): one event now, and a count."""
    s = misbehave(tmp_path, 0, comebacks=10, sets=["--set", "max_time_s=200",
                                                   "--set", "target.position_m=[1000,1000]"])
    (lost,) = s["lost_robots"]
    assert lost["robot"] == 1 and lost["cause"] == "withheld-poses"
    back = [e for e in s["events"] if "came back after it was lost" in e["text"]]
    assert len(back) == 1, back
    key = [k for k in s["rejected_messages"] if k.endswith("/alive/robot/1")]
    # each coming back counted (one came with the first declaration, before it was lost)
    assert len(key) == 1 and 5 <= s["rejected_messages"][key[0]] <= 10, s["rejected_messages"]


def _paused_world_run(tmp_path, name, stop_s, *sets):
    """The paper's potential run, its world SIGSTOPped for ``stop_s`` once past tick 100,
    then resumed. Returns the run's directory and summary."""
    import os
    import signal
    import subprocess
    import sys

    from tests.conftest import ROOT, SCENARIOS, load_summary
    from tests.test_interrupt import wait_for_ticks
    out = str(tmp_path / name)
    paper = os.path.join(SCENARIOS, "paper_potential.toml")
    run = subprocess.Popen([sys.executable, "-m", "zswarm.cli", "run", paper, "--out", out,
                            "--no-figures", "--no-mcap", "--no-replay", *sets],
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_ticks(out, 100, timeout_s=120)
    (world,) = subprocess.run(["pgrep", "-f", f"zswarm.world.entry --scenario {out}"],
                              capture_output=True, text=True).stdout.split()
    os.kill(int(world), signal.SIGSTOP)
    time.sleep(stop_s)
    os.kill(int(world), signal.SIGCONT)
    run.communicate(timeout=300)
    return out, load_summary(out)


def _same_files(out, reference):
    import os
    for name in ("trajectory.csv", "diagnostics.csv"):
        with open(os.path.join(out, name), "rb") as a, open(os.path.join(reference, name), "rb") as b:
            assert a.read() == b.read(), f"{name} differs from the run that was not stopped"


@pytest.mark.slow
def test_a_world_stopped_for_15_s_keeps_every_robot_and_runs_as_if_it_had_not(tmp_path,
                                                                               paper_potential_run):
    """The issue's target with default settings: the world SIGSTOPped for 15 s mid-run and
    resumed loses no robot and arrives; the stop is in the summary; and the run's files are
    the bytes of the run that was not stopped (lockstep: a robot whose session closed as the
    world resumed is sent the tick's state again and answers it again)."""
    out, s = _paused_world_run(tmp_path, "kept", 15.0)
    (stop,) = s["world_stops"]
    assert 14.5 <= stop["stopped_s"] <= 16.5, stop
    assert s["status"] == "arrived" and s["lost_robots"] == [], s["lost_robots"]
    _same_files(out, paper_potential_run[1])


def test_a_stop_past_the_worlds_lease_lapses_every_session_and_all_come_back(tmp_path,
                                                                            paper_potential_run):
    """A 6 s stop on a world lease of 4 s (runtime.world_lease_ms): every robot's session
    gives the world up after the lease, and each robot waits for it (its endpoint still
    takes connections) instead of exiting; on resume every robot is away, then back, none
    is lost, the stop is said with the lease it crossed, and the files are the bytes of the
    run that was not stopped."""
    import glob
    out, s = _paused_world_run(tmp_path, "lapsed", 6.0, "--set", "runtime.world_lease_ms=4000")
    said = [e["text"] for e in s["events"] if e["kind"] == "paused"]
    assert len(said) == 1 and "longer than the robots' hold on the world " \
        "(runtime.world_lease_ms = 4 s)" in said[0], said
    assert s["status"] == "arrived" and s["lost_robots"] == [], s["lost_robots"]
    for log in sorted(glob.glob(f"{out}/logs/robot-*.log")):
        text = open(log).read()
        assert "waiting up to 4 s for it to come back" in text and "the world is back" in text, text
    world = open(f"{out}/logs/world.log").read()
    for rid in (1, 2, 3):
        assert f"robot {rid} is away after the world's stop" in world, world
        assert f"robot {rid} is back after the world's stop" in world, world
    _same_files(out, paper_potential_run[1])


def test_a_robot_that_dies_after_ready_before_the_start_is_lost_at_once(tmp_path):
    """The leader of a closed leader-follower run, a real process of `zswarm agents`,
    SIGKILLed once it printed "ready" and before its neighbours came: the world loses it
    within a second (it used to wait out the 60 s join window and fail), its launcher says
    how it died, and robots 2 and 3, started after, fly the run without it (robot 2 leads)."""
    import math
    import os
    import signal
    import subprocess

    from tests.conftest import ROOT, SCENARIOS, load_summary
    from tests.test_misbehaving import CLI, closed_world
    scenario = os.path.join(SCENARIOS, "paper_leader_follower.toml")
    sets = ["--set", "max_time_s=6"]
    out = tmp_path / "early"
    world, endpoint, creds = closed_world(out, scenario, sets)
    deadline = time.monotonic() + 60
    first = subprocess.Popen([*CLI, "agents", scenario, "--robots", "1", "--connect", endpoint,
                              "--credentials", str(creds), *sets], cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    line = ""
    while "ready" not in line and time.monotonic() < deadline:
        line = first.stdout.readline()
        assert line or first.poll() is None, first.stderr.read()[-2000:]
    pid = int(line.split("pid ")[1].split()[0])
    log = out / "logs" / "world.log"
    while "robot 1 is up" not in log.read_text() and time.monotonic() < deadline:
        time.sleep(0.02)                     # the world has seen it
    os.kill(pid, signal.SIGKILL)
    t_kill = time.time()
    _, first_err = first.communicate(timeout=30)
    assert "agents: robot 1 process killed by SIGKILL" in first_err, first_err[-2000:]
    rest = subprocess.Popen([*CLI, "agents", scenario, "--robots", "2,3", "--connect", endpoint,
                             "--credentials", str(creds), *sets], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    world_out, world_err = world.communicate(timeout=120)
    rest.communicate(timeout=60)
    assert world.returncode == 0, world_err[-2000:]
    s = load_summary(str(out))
    (lost,) = s["lost_robots"]
    assert lost["robot"] == 1 and lost["cause"] == "token-gone" and lost["tick"] == 0, lost
    assert lost["detected_unix_s"] - t_kill < 1.0, (lost["detected_unix_s"] - t_kill, lost)
    assert "before the run started" in lost["reason"]
    assert any(e["kind"] == "leader-change" and e["robots"] == [2] for e in s["events"]), s["events"]
    assert s["ticks"] == 120 and s["status"] in ("arrived", "timeout")
    from zswarm.protocol import scenario as scn
    starts = {r["id"]: r["start_m"] for r in scn.load(scenario, ["max_time_s=6"])["robots"]}
    final = {int(k): v for k, v in s["final_states"].items()}
    for rid in (2, 3):                                   # they flew it
        assert math.dist(starts[rid], (final[rid]["x_m"], final[rid]["y_m"])) > 1.0, final[rid]
    assert math.dist(starts[1], (final[1]["x_m"], final[1]["y_m"])) < 1e-9   # it never moved
