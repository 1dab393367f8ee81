"""TLS in two commands: `zswarm certs` makes a CA and the world's and robots' certificates,
and a closed lockstep run over mutual TLS (world --tls, agents --tls) gives the loopback
run's trajectory bytes; a robot without a certificate of the swarm's CA is refused."""
import os
import stat
import subprocess
import sys
import time

from conftest import ROOT, SCENARIOS, load_summary
from zswarm.protocol.session import free_tcp_endpoint

PAPER = os.path.join(SCENARIOS, "paper_potential.toml")
CLI = [sys.executable, "-m", "zswarm.cli"]


def run_cli(*args, timeout=300):
    return subprocess.run([*CLI, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def test_certs_then_a_closed_run_over_mutual_tls(tmp_path, paper_potential_run):
    certs = tmp_path / "certs"
    made = run_cli("certs", str(certs), "--world-host", "localhost", "--robots", "1,2,3")
    assert made.returncode == 0, made.stderr
    assert sorted(os.listdir(certs)) == sorted(
        ["ca.pem", "ca.key", "world.pem", "world.key"]
        + [f"robot-{i}.{ext}" for i in (1, 2, 3) for ext in ("pem", "key")])
    assert all(stat.S_IMODE(os.stat(certs / f).st_mode) == 0o600 for f in os.listdir(certs)
               if f.endswith(".key"))
    again = run_cli("certs", str(certs), "--world-host", "localhost", "--robots", "1")
    assert again.returncode == 2 and "already holds a CA" in again.stderr

    port = free_tcp_endpoint().rsplit(":", 1)[1]
    endpoint = f"tls/localhost:{port}"
    out = tmp_path / "tls"
    world = subprocess.Popen([*CLI, "world", PAPER, "--listen", endpoint, "--out", str(out),
                              "--run-id", "mtls", "--tls", str(certs)], cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (out / "credentials").exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    # a robot whose certificate is not of this swarm's CA: refused, in one line
    other = tmp_path / "other"
    assert run_cli("certs", str(other), "--world-host", "localhost", "--robots", "1").returncode == 0
    stranger = run_cli("agent", PAPER, "--robot", "1", "--connect", endpoint, "--run-id", "mtls",
                       "--credentials", str(out / "credentials" / "robot-1.json"), "--tls", str(other))
    assert stranger.returncode == 1 and "robot 1: error: refused" in stranger.stderr
    robots = run_cli("agents", PAPER, "--robots", "1,2,3", "--connect", endpoint, "--run-id", "mtls",
                     "--credentials", str(out / "credentials"), "--tls", str(certs))
    _, w_err = world.communicate(timeout=300)
    assert robots.returncode == 0, robots.stderr[-2000:]
    assert world.returncode == 0, w_err[-2000:]
    _, clean = paper_potential_run
    with open(os.path.join(clean, "trajectory.csv"), "rb") as a, open(out / "trajectory.csv", "rb") as b:
        assert a.read() == b.read()
    assert load_summary(str(out))["status"] == "arrived"


def test_tls_needs_tls_endpoints_and_the_files(tmp_path):
    plain = run_cli("agent", PAPER, "--robot", "1", "--connect", "tcp/127.0.0.1:7447",
                    "--tls", str(tmp_path))
    assert plain.returncode == 2 and "must be tls/HOST:PORT endpoints" in plain.stderr
    empty = run_cli("agent", PAPER, "--robot", "1", "--connect", "tls/localhost:7447",
                    "--tls", str(tmp_path))
    assert empty.returncode == 2 and "missing ca.pem" in empty.stderr and "zswarm certs" in empty.stderr
