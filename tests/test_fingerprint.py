"""World and robots must run the same scenario: a robot host with another file or --set is
refused in one line on both sides, not run quietly with different maths."""
import os
import subprocess
import sys
import time

from tests.conftest import ROOT, SCENARIOS, load_summary
from zswarm.protocol import scenario as scn
from zswarm.protocol.session import free_tcp_endpoint

PAPER = os.path.join(SCENARIOS, "paper_potential.toml")


def test_fingerprint_follows_the_resolved_scenario(tmp_path):
    a = scn.load(PAPER)
    copy = tmp_path / "copy.toml"
    copy.write_text(scn.dumps(a))
    assert scn.fingerprint(scn.load(str(copy))) == scn.fingerprint(a)   # the run dir's copy
    assert scn.fingerprint(scn.load(PAPER, ["gains.k1=2"])) != scn.fingerprint(a)
    assert scn.fingerprint(scn.load(PAPER, [], 7)) != scn.fingerprint(a)


def mismatched_run(tmp_path, closed: bool):
    endpoint = free_tcp_endpoint()
    out = str(tmp_path / "mismatch")
    cli = [sys.executable, "-m", "zswarm.cli"]
    world = subprocess.Popen([*cli, "world", PAPER, "--listen", endpoint, "--out", out,
                              "--run-id", "fp", "--no-replay"] + ([] if closed else ["--open"]),
                             cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    creds = []
    if closed:
        path = os.path.join(out, "credentials")
        deadline = time.monotonic() + 60
        while not os.path.exists(path) and time.monotonic() < deadline:
            time.sleep(0.02)
        creds = ["--credentials", path]
    robots = subprocess.run([*cli, "agents", PAPER, "--robots", "1,2,3", "--connect", endpoint,
                             "--run-id", "fp", "--set", "gains.k1=2", *creds], cwd=ROOT,
                            capture_output=True, text=True, timeout=120)
    _, w_err = world.communicate(timeout=120)
    assert robots.returncode != 0
    assert "the world runs another scenario" in robots.stderr, robots.stderr[-2000:]
    assert world.returncode == 1, w_err[-2000:]
    errors = [ln for ln in w_err.splitlines() if ln.startswith("zswarm: error:")]
    assert len(errors) == 1, w_err[-2000:]
    return errors[0], load_summary(out)


def test_robots_with_another_scenario_are_refused_in_a_closed_run_on_both_sides(tmp_path):
    """Closed run: each mismatched robot is refused (lost, with the reason and the typed
    cause), not the run; with all three refused nothing is stepped with mixed maths."""
    error, s = mismatched_run(tmp_path, closed=True)
    assert "every robot was lost" in error and "another scenario's fingerprint" in error
    assert s["status"] == "failed" and s["ticks"] == 0
    assert sorted(lost["robot"] for lost in s["lost_robots"]) == [1, 2, 3]
    assert all(lost["cause"] == "other-scenario" and "runs another scenario" in lost["reason"]
               for lost in s["lost_robots"]), s["lost_robots"]


CLI = [sys.executable, "-m", "zswarm.cli"]
SHORT = ["--set", "max_time_s=3"]


def world_and_two_robots(tmp_path, run_id):
    """A closed paper run whose robots 1 and 2 are started well: (world, good, endpoint,
    out, credentials folder); robot 3 is the test's."""
    endpoint = free_tcp_endpoint()
    out = str(tmp_path / run_id)
    world = subprocess.Popen([*CLI, "world", PAPER, "--listen", endpoint, "--out", out,
                              "--run-id", run_id, "--no-replay", *SHORT],
                             cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    path = os.path.join(out, "credentials")
    deadline = time.monotonic() + 60
    while not os.path.exists(path) and time.monotonic() < deadline:
        time.sleep(0.02)
    good = subprocess.Popen([*CLI, "agents", PAPER, "--robots", "1,2", "--connect", endpoint,
                             "--credentials", path, *SHORT], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return world, good, endpoint, out, path


def test_one_robot_with_another_scenario_is_refused_and_the_run_goes_on(tmp_path):
    world, good, endpoint, out, path = world_and_two_robots(tmp_path, "fp1")
    odd = subprocess.run([*CLI, "agent", PAPER, "--robot", "3", "--connect", endpoint,
                          "--credentials", os.path.join(path, "robot-3.json"), *SHORT,
                          "--set", "gains.k1=2"], cwd=ROOT, capture_output=True, text=True,
                         timeout=120)
    good.communicate(timeout=120)
    _, w_err = world.communicate(timeout=120)
    assert odd.returncode != 0 and "the world runs another scenario" in odd.stderr, odd.stderr[-2000:]
    assert world.returncode == 0, w_err[-2000:]
    s = load_summary(out)
    assert s["status"] == "timeout" and s["ticks"] == 60       # the other two went on
    (lost,) = s["lost_robots"]
    assert lost["robot"] == 3 and lost["cause"] == "other-scenario", lost
    assert "runs another scenario" in lost["reason"] and lost["tick"] == 0


def test_in_an_open_run_they_are_rejected_and_lost_with_the_reason(tmp_path):
    """Open run: a command is not authenticated, so a stranger's must not end the run; the
    mismatched robots stop by themselves and are lost, and the reasons say why."""
    error, s = mismatched_run(tmp_path, closed=False)
    assert "every robot was lost" in error and "another scenario's fingerprint" in error
    assert s["ticks"] <= 1
    assert all("another scenario's fingerprint" in lost["reason"] for lost in s["lost_robots"])
    assert any("runs another scenario" in k or "runs another scenario" in str(v)
               for k, v in s["rejected_messages"].items()) or any(
        "runs another scenario" in e["text"] for e in s["events"])


ODD_SLOTS = ("from zswarm.protocol import formation\n"
             "formation.slots_digest = lambda sc: 'deadbeef'\n")


def test_a_robot_that_computed_other_slots_is_refused_in_one_line(tmp_path):
    """The same scenario, but one robot process computes another slot map (as another
    version of zswarm or scipy would): the world refuses it, naming the slot map, and the
    others go on."""
    world, good, endpoint, out, path = world_and_two_robots(tmp_path, "fps")
    site = tmp_path / "site"          # the robot process loads it at start
    site.mkdir()
    (site / "sitecustomize.py").write_text(ODD_SLOTS)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])}
    odd = subprocess.run([sys.executable, "-m", "zswarm.agents.process", "--scenario", PAPER,
                          "--robot", "3", "--run-id", "fps", "--connect", endpoint,
                          "--credentials", os.path.join(path, "robot-3.json"), *SHORT], cwd=ROOT,
                         capture_output=True, text=True, timeout=120, env=env)
    good.communicate(timeout=120)
    _, w_err = world.communicate(timeout=120)
    assert odd.returncode != 0 and "another formation slot map" in odd.stderr, odd.stderr[-2000:]
    assert world.returncode == 0, w_err[-2000:]
    s = load_summary(out)
    (lost,) = s["lost_robots"]
    assert lost["robot"] == 3 and lost["cause"] == "other-scenario", lost
    assert "another formation slot map (digest deadbeef" in lost["reason"], lost


def test_slots_do_not_depend_on_the_order_of_the_robot_list():
    """Square-corner starts tie the assignment: the slots are the same with the robot list
    reversed (and so is the digest every process sends)."""
    raw = {"name": "ties", "dt_s": 0.05, "max_time_s": 10.0, "target": {"position_m": [-20.0, 1.0]},
           "robots": [{"id": i + 1, "start_m": list(p)} for i, p in
                      enumerate([(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)])],
           "formation": {"shape": "line", "side_m": 2.0}}
    a = scn.validate(raw)
    raw["robots"].reverse()
    b = scn.validate(raw)
    from zswarm.protocol import formation
    assert formation.slots(a) == formation.slots(b)
    assert formation.slots_digest(a) == formation.slots_digest(b)
