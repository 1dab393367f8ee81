"""A robot runs as SCHED_BATCH (zswarm.protocol.lifetime.batch_scheduling): it and every
thread it starts later, so that robots waking on their states do not preempt the world."""
import ast
import os
import subprocess
import sys

import pytest

CHILD = r"""
import os, threading
from zswarm.protocol import lifetime
took = lifetime.batch_scheduling()
seen = {}
def note():
    seen["thread"] = os.sched_getscheduler(threading.get_native_id())
t = threading.Thread(target=note); t.start(); t.join()
print(repr((took, os.sched_getscheduler(0), seen["thread"])))
"""


@pytest.mark.skipif(not hasattr(os, "SCHED_BATCH"), reason="SCHED_BATCH is Linux's")
@pytest.mark.parametrize("setting, batch", [(None, True), ("normal", False)])
def test_a_robot_and_the_threads_it_starts_run_as_batch(setting, batch):
    env = {k: v for k, v in os.environ.items() if k != "ZSWARM_ROBOT_SCHED"}
    if setting:
        env["ZSWARM_ROBOT_SCHED"] = setting
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    took, main, thread = ast.literal_eval(out.stdout.strip().splitlines()[-1])
    want = os.SCHED_BATCH if batch else os.SCHED_OTHER
    assert (took, main, thread) == (batch, want, want)


def test_a_robot_process_waiting_for_its_world_runs_every_thread_as_batch():
    """The robot's real entry point, its hub not up yet: the process and the threads it has
    started by then (its session's opening, Zenoh's) are all SCHED_BATCH."""
    import time

    from conftest import SCENARIOS

    from zswarm.protocol.session import free_tcp_endpoint
    scenario = os.path.join(SCENARIOS, "paper_potential.toml")
    env = {k: v for k, v in os.environ.items() if k != "ZSWARM_ROBOT_SCHED"}
    proc = subprocess.Popen([sys.executable, "-m", "zswarm.agents.process", "--scenario", scenario,
                             "--robot", "1", "--connect", free_tcp_endpoint(), "--run-id", "sched-test"],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30
        tids: list[int] = []
        while time.monotonic() < deadline and len(tids) < 3 and proc.poll() is None:
            time.sleep(0.2)
            tids = [int(t) for t in os.listdir(f"/proc/{proc.pid}/task")]
        assert proc.poll() is None and len(tids) >= 3, "the robot did not wait for its world"
        policies = {os.sched_getscheduler(t) for t in tids}
    finally:
        proc.kill()
        proc.wait()
    assert policies == {os.SCHED_BATCH}
