"""Ctrl-C / SIGTERM to `zswarm run`, and a world that dies: every child gone, files whole."""
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.conftest import ROOT, SCENARIOS, load_summary, zswarm
from zswarm.world.record import read_trajectory


def children_of(pid):
    kids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
                with open(f"/proc/{entry}/cmdline", "rb") as fh:
                    cmd = fh.read().replace(b"\0", b" ").decode()
            except OSError:
                continue
            if int(fields[1]) == pid:
                kids.append((int(entry), cmd))
    return kids


def descendants(pid):
    """Every process under pid (robots are forked by the launcher's fork server)."""
    out, todo = [], [pid]
    while todo:
        kids = children_of(todo.pop())
        out += kids
        todo += [k for k, _ in kids]
    return out


def robot_pid(out, rid, timeout_s=30):
    """A robot's pid, from the line its process logs when it is ready."""
    import re
    path = os.path.join(out, "logs", f"robot-{rid}.log")
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if os.path.exists(path):
            with open(path) as fh:
                m = re.search(r"pid (\d+) ready", fh.read())
            if m:
                return int(m.group(1))
        time.sleep(0.02)
    raise AssertionError(f"robot {rid} never logged its pid")


def alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def start_long_run(out):
    # a far target and a long horizon: the run is still going when we interrupt it
    return subprocess.Popen([sys.executable, "-m", "zswarm.cli", "run",
                             os.path.join(SCENARIOS, "paper_potential.toml"), "--out", out,
                             "--set", "target.position_m=[400,300]", "--set", "max_time_s=600",
                             "--no-figures", "--quiet"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_ticks(out, ticks, timeout_s=60):
    path = os.path.join(out, "trajectory.csv")
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if os.path.exists(path) and os.path.getsize(path) > 0:
            with open(path) as fh:
                if sum(1 for _ in fh) > 3 * ticks:
                    return
        time.sleep(0.05)
    raise AssertionError(f"the run did not reach tick {ticks}")


def test_sigint_leaves_no_process_and_whole_files(tmp_path):
    out = str(tmp_path / "interrupted")
    proc = start_long_run(out)
    wait_for_ticks(out, 150)
    kids = descendants(proc.pid)
    assert len([k for k, c in kids if "zswarm.world.entry" in c]) == 1
    assert {robot_pid(out, r) for r in (1, 2, 3)} <= {k for k, _ in kids}
    titles = dict(kids)                           # ps and top tell the robots apart
    assert all(titles[robot_pid(out, r)].startswith(f"zswarm robot {r} run ") for r in (1, 2, 3))
    assert len([c for c in titles.values() if c.startswith("zswarm world run ")]) == 1
    assert len([c for c in titles.values() if c.startswith("zswarm recorder ")]) == 1
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert not [pid for pid, _ in kids if alive(pid)]
    s = load_summary(out)
    assert s["status"] == "interrupted" and s["ticks"] >= 150
    assert all(p["exit_code"] is not None for p in s["processes"].values())
    rows = read_trajectory(os.path.join(out, "trajectory.csv"))
    assert len(rows) == 3 * s["ticks"]
    check = zswarm("replay", out, "--check")
    assert check.returncode == 0, check.stderr
    assert "status: interrupted" in stdout


@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_world_killed_robots_exit_and_run_is_reported_failed(tmp_path):
    out = str(tmp_path / "world-killed")
    proc = start_long_run(out)
    wait_for_ticks(out, 150)
    kids = children_of(proc.pid)
    world = [pid for pid, cmd in kids if "zswarm.world.entry" in cmd]
    robots = [robot_pid(out, r) for r in (1, 2, 3)]
    assert len(world) == 1
    os.kill(world[0], signal.SIGKILL)
    t_kill = time.monotonic()
    while any(alive(p) for p in robots) and time.monotonic() - t_kill < 10:
        time.sleep(0.01)
    robots_gone_s = time.monotonic() - t_kill
    stdout, stderr = proc.communicate(timeout=60)
    assert robots_gone_s < 10, "robots must exit by themselves when the world dies"
    assert proc.returncode == 1
    err_lines = [ln for ln in stderr.splitlines() if ln.startswith("zswarm: error:")]
    assert len(err_lines) == 1 and "world" in err_lines[0], stderr
    s = load_summary(out)
    assert s["status"] == "failed" and "world" in s["reason"]
    assert s["processes"]["world"]["exit_code"] == -signal.SIGKILL
    # what was flushed before the kill is still readable
    rows = read_trajectory(os.path.join(out, "trajectory.csv"))
    assert len(rows) >= 3 * 100
    import rerun as rr
    entities = {c.entity_path for c in rr.chunk.RrdReader(os.path.join(out, "replay.rrd")).stream()}
    assert "/map/robots/1" in entities
