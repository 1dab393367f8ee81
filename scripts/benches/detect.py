"""`zswarm detect`: measure how fast faults are noticed, for real: a robot killed
(SIGKILL), a robot hung (SIGSTOP), the world killed. Prints the detection times.

Goals: kill <= 0.1 s, hang <= 1.5 s (the robots' 1 s Zenoh lease), world loss: every
robot process gone within 2 s.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time

from zswarm.benches.bench import HERE, SCEN
from zswarm.world import procstat

LONG = ["--set", "target.position_m=[400,300]", "--set", "max_time_s=600", "--no-figures",
        "--no-replay", "--quiet"]


def _start(out: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "zswarm.cli", "run",
                             os.path.join(SCEN, "paper_potential.toml"), "--out", out, *LONG],
                            cwd=HERE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _wait_running(out: str, timeout_s: float = 60.0) -> None:
    path = os.path.join(out, "trajectory.csv")
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if os.path.exists(path) and os.path.getsize(path) > 40_000:
            return
        time.sleep(0.02)
    raise RuntimeError("the run did not start")


def _started(base: str, name: str):
    run = os.path.join(base, name)
    p = _start(run)
    _wait_running(run)
    return run, p


def _pid(launcher: int, needle: str) -> int:
    for pid in procstat.children(launcher):
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            if needle in fh.read().replace(b"\0", b" ").decode() + " ":
                return pid
    raise RuntimeError(f"no process matching {needle!r}")


def _robot_pid(out: str, rid: int) -> int:
    import re
    with open(os.path.join(out, "logs", f"robot-{rid}.log")) as fh:
        return int(re.search(r"pid (\d+) ready", fh.read()).group(1))


def _lost_after(out: str, launcher: subprocess.Popen, t0: float, robot: int, timeout_s: float,
                before_stop=None) -> float:
    """Seconds from t0 until the world logged robot `robot` lost (from its summary)."""
    deadline = time.monotonic() + timeout_s
    log = os.path.join(out, "logs", "world.log")
    while time.monotonic() < deadline:
        with open(log) as fh:
            if f"robot {robot} lost" in fh.read():
                break
        time.sleep(0.01)
    if before_stop:
        before_stop()
    launcher.send_signal(signal.SIGINT)
    launcher.wait(60)
    with open(os.path.join(out, "summary.json")) as fh:
        lost = [r for r in json.load(fh)["lost_robots"] if r["robot"] == robot]
    if not lost:
        raise RuntimeError(f"robot {robot} was never declared lost")
    return lost[0]["detected_unix_s"] - t0


def measure() -> dict:
    base = tempfile.mkdtemp(prefix="zswarm-detect-")
    out = {}
    run, p = _started(base, "kill")
    victim = _robot_pid(run, 2)
    t0 = time.time()
    os.kill(victim, signal.SIGKILL)
    out["kill_detect_s"] = _lost_after(run, p, t0, 2, 30)

    run, p = _started(base, "hang")
    victim = _robot_pid(run, 3)
    t0 = time.time()
    os.kill(victim, signal.SIGSTOP)
    out["hang_detect_s"] = _lost_after(run, p, t0, 3, 30,
                                       before_stop=lambda: os.kill(victim, signal.SIGCONT))

    run, p = _started(base, "world")
    world = _pid(p.pid, "zswarm.world.entry")
    robots = [_robot_pid(run, r) for r in (1, 2, 3)]
    t0 = time.monotonic()
    os.kill(world, signal.SIGKILL)
    while any(procstat.alive(r) for r in robots) and time.monotonic() - t0 < 30:
        time.sleep(0.002)
    out["world_loss_robots_gone_s"] = time.monotonic() - t0
    p.wait(60)
    out["world_loss_launcher_exit_code"] = p.returncode
    return out


def main() -> int:
    fig = measure()
    goals = {"kill_detect_s": 0.1, "hang_detect_s": 1.5, "world_loss_robots_gone_s": 2.0}
    for k, v in fig.items():
        goal = f"  (goal <= {goals[k]} s)" if k in goals else ""
        print(f"{k:32s} {v:10.3f}{goal}" if isinstance(v, float) else f"{k:32s} {v:>10}")
    return 0
