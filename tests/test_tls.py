"""TLS on the links (an option for runs across machines), on loopback: the world listens on
a tls/ endpoint with a certificate, robots verify it against the CA, through
--zenoh-config files, on a closed run."""
import os
import shutil
import subprocess
import sys
import time

import pytest

from tests.conftest import ROOT, SCENARIOS, load_summary
from zswarm.protocol.session import free_tcp_endpoint

PAPER = os.path.join(SCENARIOS, "paper_potential.toml")


def openssl(*args, cwd):
    r = subprocess.run(["openssl", *args], cwd=cwd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.fixture
def certs(tmp_path):
    if not shutil.which("openssl"):
        pytest.skip("openssl is not installed: cannot make test certificates")
    d = str(tmp_path)
    openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.pem",
            "-days", "2", "-subj", "/CN=zswarm test CA", cwd=d)
    openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "server.key", "-out", "server.csr",
            "-subj", "/CN=localhost", cwd=d)
    with open(os.path.join(d, "san.ext"), "w") as fh:
        fh.write("subjectAltName=DNS:localhost\n")
    openssl("x509", "-req", "-in", "server.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
            "-CAcreateserial", "-out", "server.pem", "-days", "2", "-extfile", "san.ext", cwd=d)
    world = os.path.join(d, "world.json5")
    robots = os.path.join(d, "robots.json5")
    with open(world, "w") as fh:
        key, pem = os.path.join(d, "server.key"), os.path.join(d, "server.pem")
        fh.write(f'{{transport: {{link: {{tls: {{listen_private_key: "{key}", '
                 f'listen_certificate: "{pem}"}}}}}}}}')
    with open(robots, "w") as fh:
        ca = os.path.join(d, "ca.pem")
        fh.write(f'{{transport: {{link: {{tls: {{root_ca_certificate: "{ca}"}}}}}}}}')
    return world, robots


def test_closed_run_over_tls(certs, tmp_path):
    world_conf, robot_conf = certs
    port = free_tcp_endpoint().rsplit(":", 1)[1]
    endpoint = f"tls/localhost:{port}"
    out = str(tmp_path / "tls-run")
    cli = [sys.executable, "-m", "zswarm.cli"]
    world = subprocess.Popen([*cli, "world", PAPER, "--listen", endpoint, "--out", out,
                              "--zenoh-config", world_conf, "--run-id", "tls", "--set", "max_time_s=5",
                              "--no-replay"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    creds = os.path.join(out, "credentials")
    deadline = time.monotonic() + 60
    while not os.path.exists(creds) and time.monotonic() < deadline:
        time.sleep(0.02)
    robots = subprocess.run([*cli, "agents", PAPER, "--robots", "1,2,3", "--connect", endpoint,
                             "--zenoh-config", robot_conf, "--credentials", creds, "--run-id", "tls",
                             "--set", "max_time_s=5"], cwd=ROOT, capture_output=True, text=True,
                            timeout=300)
    _, w_err = world.communicate(timeout=300)
    assert robots.returncode == 0, robots.stderr[-2000:]
    assert world.returncode == 0, w_err[-2000:]
    s = load_summary(out)
    assert s["ticks"] == 100 and s["status"] == "timeout"
