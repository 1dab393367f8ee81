"""How long a robot takes to say it was refused, with a swarm running beside it.

    python -m zswarm.benches.refusal [--tries 6]

Starts a closed `zswarm run` of swarm_30 (far target, long enough for every try), then
starts `zswarm agents --robots 1` without credentials against its world, ``tries`` times,
and prints the seconds from that command's start to its exit with the refusal line
(issue 23's bar: 5 s). Each try is checked: exit 1 and one line "robot 1: error: refused".
"""
from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

from zswarm import IMPORT_ROOT
from zswarm.scenarios import HERE as SCENARIOS


def _world_of(out: str, timeout_s: float = 120.0) -> tuple[str, str]:
    """(endpoint, run id) from the world's log, once the run is past its start."""
    log, traj = os.path.join(out, "logs", "world.log"), os.path.join(out, "trajectory.csv")
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if os.path.exists(traj) and os.path.getsize(traj) > 10_000:
            with open(log) as fh:
                found = re.search(r"listening on (\S+), run (\S+)", fh.read())
            if found:
                return found.group(1), found.group(2)
        time.sleep(0.1)
    raise SystemExit("refusal bench: the swarm did not start")


def refusal_times(*, tries: int = 6) -> list[float]:
    scenario = os.path.join(SCENARIOS, "swarm_30.toml")
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "swarm")
        run = subprocess.Popen(
            [sys.executable, "-m", "zswarm.cli", "run", scenario, "--out", out, "--quiet",
             "--no-figures", "--no-replay", "--no-mcap", "--set", "max_time_s=600",
             "--set", "target.position_m=[500, 500]"],
            cwd=IMPORT_ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            endpoint, run_id = _world_of(out)
            times = []
            for _ in range(tries):
                t0 = time.monotonic()
                agent = subprocess.run(
                    [sys.executable, "-m", "zswarm.cli", "agents", scenario, "--robots", "1",
                     "--connect", endpoint, "--run-id", run_id],
                    cwd=IMPORT_ROOT, capture_output=True, text=True, timeout=120)
                times.append(time.monotonic() - t0)
                said = [ln for ln in agent.stderr.splitlines() if ln.startswith("robot 1: error: refused")]
                if agent.returncode != 1 or len(said) != 1:
                    raise SystemExit(f"refusal bench: the robot was not refused in one line "
                                     f"(exit {agent.returncode}): {agent.stderr.strip()[-300:]}")
                if run.poll() is not None:
                    raise SystemExit("refusal bench: the swarm ended before the tries did")
        finally:
            run.terminate()
            run.wait(60)
    return times


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m zswarm.benches.refusal", description=__doc__.splitlines()[0])
    ap.add_argument("--tries", type=int, default=6)
    args = ap.parse_args(argv)
    times = refusal_times(tries=args.tries)
    load = os.getloadavg()[0]
    print(f"refusal beside 30 running robots (load {load:.1f}): "
          + ", ".join(f"{t:.2f}" for t in times) + " s")
    print(f"median {statistics.median(times):.2f} s, max {max(times):.2f} s (bar 5 s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
