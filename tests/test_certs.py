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
    # one folder per host, each with what that host needs; the CA's key in ca/ only
    layout = {d: sorted(os.listdir(certs / d)) for d in os.listdir(certs)}
    assert layout == {"ca": ["ca.key", "ca.pem"], "world": ["ca.pem", "world.key", "world.pem"],
                      **{f"robot-{i}": ["ca.pem", f"robot-{i}.key", f"robot-{i}.pem"]
                         for i in (1, 2, 3)}}
    for d, files in layout.items():
        assert stat.S_IMODE(os.stat(certs / d).st_mode) == 0o700
        assert all(stat.S_IMODE(os.stat(certs / d / f).st_mode) == 0o600
                   for f in files if f.endswith(".key"))
    # its output tells each host which folder it gets
    for line in (f"{certs}/world/ ", f"--tls {certs}/world", f"--tls {certs}/robot-2"):
        assert line in made.stdout, made.stdout
    again = run_cli("certs", str(certs), "--world-host", "localhost", "--robots", "1")
    assert again.returncode == 2 and "already holds a CA" in again.stderr

    port = free_tcp_endpoint().rsplit(":", 1)[1]
    endpoint = f"tls/localhost:{port}"
    out = tmp_path / "tls"
    world = subprocess.Popen([*CLI, "world", PAPER, "--listen", endpoint, "--out", str(out),
                              "--run-id", "mtls", "--tls", str(certs / "world")], cwd=ROOT,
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


def test_a_robot_with_another_robots_certificate_gets_nothing(tmp_path):
    """With mutual TLS the access policy also binds robot i to its certificate's name:
    robot 1's own credentials under robot 2's certificate may publish nothing, so robot 1
    never joins (the world says so) while robots 2 and 3 did."""
    import shutil
    certs = tmp_path / "certs"
    assert run_cli("certs", str(certs), "--world-host", "localhost", "--robots", "1,2,3").returncode == 0
    swapped = tmp_path / "swapped"
    swapped.mkdir()
    shutil.copy(certs / "ca" / "ca.pem", swapped / "ca.pem")
    for ext in ("pem", "key"):                         # robot 2's pair in robot 1's place
        shutil.copy(certs / "robot-2" / f"robot-2.{ext}", swapped / f"robot-1.{ext}")
    port = free_tcp_endpoint().rsplit(":", 1)[1]
    endpoint = f"tls/localhost:{port}"
    out = tmp_path / "w"
    fast = ["--set", "runtime.ready_timeout_s=6"]
    world = subprocess.Popen([*CLI, "world", PAPER, "--listen", endpoint, "--out", str(out),
                              "--run-id", "cn", "--tls", str(certs), "--no-replay", *fast], cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (out / "credentials").exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    creds = out / "credentials"
    others = subprocess.Popen([*CLI, "agents", PAPER, "--robots", "2,3", "--connect", endpoint,
                               "--run-id", "cn", "--credentials", str(creds), "--tls", str(certs), *fast],
                              cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    one = run_cli("agent", PAPER, "--robot", "1", "--connect", endpoint, "--run-id", "cn",
                  "--credentials", str(creds / "robot-1.json"), "--tls", str(swapped), *fast)
    _, w_err = world.communicate(timeout=120)
    others.communicate(timeout=120)
    assert world.returncode == 1, w_err[-2000:]
    reason = load_summary(str(out))["reason"]
    assert "robots [1] never joined" in reason, reason
    assert one.returncode != 0


def test_secrets_others_can_read_are_refused_in_one_line(tmp_path):
    """A credentials file or a private key with mode 0644 is refused, as ssh refuses such a
    key, naming the file and the fix; --allow-readable-secrets takes it knowingly."""
    certs = tmp_path / "certs"
    assert run_cli("certs", str(certs), "--world-host", "localhost", "--robots", "1").returncode == 0
    key = certs / "robot-1" / "robot-1.key"
    os.chmod(key, 0o644)
    endpoint = f"tls/localhost:{free_tcp_endpoint().rsplit(':', 1)[1]}"
    fast = ["--set", "runtime.ready_timeout_s=2"]
    loose = run_cli("agent", PAPER, "--robot", "1", "--connect", endpoint, "--tls", str(certs), *fast)
    assert loose.returncode == 2, loose.stderr
    err = loose.stderr.strip().splitlines()
    assert len(err) == 1 and "permissions 0644 are too open" in err[0] and str(key) in err[0]
    assert f"chmod 600 {key}" in err[0] and "Traceback" not in loose.stderr
    creds = tmp_path / "robot-1.json"
    creds.write_text('{"run_id": "x", "users": {"robot1": "secret"}}')
    os.chmod(creds, 0o640)
    plain = run_cli("agent", PAPER, "--robot", "1", "--connect", "tcp/127.0.0.1:1",
                    "--credentials", str(creds), *fast)
    assert plain.returncode == 2 and "permissions 0640 are too open" in plain.stderr, plain.stderr
    # knowingly: the files are taken, and the robot goes on to look for its world
    taken = subprocess.Popen([*CLI, "agent", PAPER, "--robot", "1", "--connect", endpoint,
                              "--tls", str(certs), "--run-id", "x", "--allow-readable-secrets"],
                             cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)
    still = taken.poll() is None                     # connecting: nothing refused it
    taken.terminate()
    _, err = taken.communicate(timeout=30)
    assert still and "too open" not in err, err[-2000:]
