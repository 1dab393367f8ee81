"""Every process answers Ctrl-C and SIGTERM in every state, a robot dies with its parent,
and a robot the world refuses says so and leaves: real processes, real sockets."""
import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import ROOT, SCENARIOS

from zswarm.protocol.session import free_tcp_endpoint
from zswarm.world import procstat
from zswarm.world.procstat import alive

PAPER = os.path.join(SCENARIOS, "paper_potential.toml")
CLI = [sys.executable, "-m", "zswarm.cli"]


def children_of(pid: int) -> set[int]:
    """Every process under pid, children and theirs."""
    return set(procstat.descendants(pid))


def wait_for(predicate, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


def catches(pid: int, signum: int) -> bool:
    """Whether pid has its own handler for signum (its SigCgt mask in /proc). A process
    started from a shell's background job inherits SIGINT ignored until the CLI's first
    line takes it over; a Ctrl-C before that is ignored, as the shell asked."""
    try:
        with open(f"/proc/{pid}/status") as f:
            mask = next(int(ln.split()[1], 16) for ln in f if ln.startswith("SigCgt:"))
    except (OSError, StopIteration):
        return False
    return bool(mask >> (signum - 1) & 1)


def nothing_listens() -> str:
    return free_tcp_endpoint()          # a port that was free: nothing accepts there


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("command", [["agent", "--robot", "2"], ["agents", "--robots", "1,2,3"]])
def test_robots_connecting_to_nothing_end_within_a_second(command, sig):
    proc = subprocess.Popen([*CLI, *command[:1], PAPER, *command[1:], "--connect", nothing_listens(),
                             "--run-id", "nothing"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    want = 1 if command[0] == "agent" else 3
    assert wait_for(lambda: len(children_of(proc.pid)) >= want, 30)
    time.sleep(1.0)                               # connecting: zenoh.open retries for ever
    kids = children_of(proc.pid)
    sent = time.monotonic()
    proc.send_signal(sig)
    code = proc.wait(timeout=10)
    assert wait_for(lambda: not any(alive(k) for k in kids), 1.0)
    assert time.monotonic() - sent < 1.5
    assert code == 130, proc.stderr.read()[-2000:]


def test_a_robot_whose_agent_is_killed_goes_within_a_second():
    proc = subprocess.Popen([*CLI, "agent", PAPER, "--robot", "1", "--connect", nothing_listens(),
                             "--run-id", "nothing"], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    assert wait_for(lambda: children_of(proc.pid), 30)
    time.sleep(1.0)
    (robot,) = children_of(proc.pid)
    proc.kill()
    proc.wait(timeout=10)
    assert wait_for(lambda: not alive(robot), 1.0)


def test_a_world_waiting_for_robots_ends_on_sigint(tmp_path):
    out = tmp_path / "w"
    proc = subprocess.Popen([*CLI, "world", PAPER, "--listen", free_tcp_endpoint(), "--out", str(out),
                             "--no-replay"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert wait_for(lambda: (out / "credentials").exists(), 60)
    time.sleep(0.5)
    kids = children_of(proc.pid)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=10) == 130
    assert wait_for(lambda: not any(alive(k) for k in kids), 1.0)


@pytest.mark.parametrize("credentials", ["none", "another run's"])
def test_a_refused_robot_says_so_and_leaves(tmp_path, credentials):
    endpoint = free_tcp_endpoint()
    out = tmp_path / "w"
    world = subprocess.Popen([*CLI, "world", PAPER, "--listen", endpoint, "--out", str(out),
                              "--run-id", "closed1", "--no-replay"], cwd=ROOT,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        assert wait_for(lambda: (out / "credentials").exists(), 60)
        extra = []
        if credentials != "none":
            from zswarm.protocol import security
            other = tmp_path / "other.json"
            security.write_bundle(str(other), security.make_bundle("closed1", [1, 2, 3]))
            extra = ["--credentials", str(other)]
        started = time.monotonic()
        robot = subprocess.run([*CLI, "agent", PAPER, "--robot", "1", "--connect", endpoint,
                                "--run-id", "closed1", *extra], cwd=ROOT, capture_output=True,
                               text=True, timeout=60)
        took = time.monotonic() - started
    finally:
        world.send_signal(signal.SIGINT)
        world.wait(timeout=30)
    lines = [ln for ln in robot.stderr.splitlines() if ln.startswith("robot 1: error")]
    assert robot.returncode == 1 and took < 7.0, robot.stderr[-2000:]
    assert len(lines) == 1 and lines[0].startswith("robot 1: error: refused:")
    assert ("give --credentials" if credentials == "none" else "this run's file for robot 1") in lines[0]
    assert "Traceback" not in robot.stderr


@pytest.mark.parametrize("after_s", [0.3, 0.8])
def test_a_run_interrupted_during_start_up_leaves_nothing(tmp_path, after_s):
    out = tmp_path / "early"
    proc = subprocess.Popen([*CLI, "run", os.path.join(SCENARIOS, "swarm_10.toml"), "--out", str(out)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(after_s)
    assert wait_for(lambda: catches(proc.pid, signal.SIGINT), 30)   # the CLI's first line ran
    kids = children_of(proc.pid)
    proc.send_signal(signal.SIGINT)
    code = proc.wait(timeout=20)
    assert code == 130, proc.stderr.read()[-2000:]
    assert wait_for(lambda: not any(alive(k) for k in kids | children_of(proc.pid)), 1.0)
    assert not [p for p in out.rglob(".tmp-*")]          # no half-written file



def _run_into_an_extensions_start_up(ctrl_c: bool):
    """A stand-in for cmd_run that loads a module whose C start-up turns the Ctrl-C it is
    given into its own error, as pybind11's modules do (scipy.optimize's HiGHS)."""
    def cmd_run(args, argv):
        try:
            if ctrl_c:
                os.kill(os.getpid(), signal.SIGINT)
            time.sleep(2.0)
        except KeyboardInterrupt:
            pass
        raise ImportError("initialization failed")
    return cmd_run


@pytest.mark.parametrize("ctrl_c", [True, False])
def test_an_error_that_a_ctrl_c_became_ends_the_command_as_interrupted(monkeypatch, capsys, tmp_path,
                                                                        ctrl_c):
    from zswarm import cli
    monkeypatch.setattr(cli, "cmd_run", _run_into_an_extensions_start_up(ctrl_c))
    monkeypatch.setattr(cli, "_INTERRUPTS", [])
    before = signal.getsignal(signal.SIGINT)
    argv = ["run", os.path.join(SCENARIOS, "swarm_10.toml"), "--out", str(tmp_path / "r")]
    try:
        if ctrl_c:
            assert cli._main(argv) == 130
            assert capsys.readouterr().err.strip() == "zswarm: interrupted"
        else:                                 # the same error with no Ctrl-C is not hidden
            with pytest.raises(ImportError, match="initialization failed"):
                cli._main(argv)
    finally:
        signal.signal(signal.SIGINT, before)
