"""Two hosts on one machine: network namespaces joined by a veth pair. The world in one,
the robots in the other, talking over the veth addresses only."""
import json
import os
import subprocess
import sys
import time
import uuid

import pytest

from tests.conftest import ROOT, SCENARIOS, load_summary

PAPER = os.path.join(SCENARIOS, "paper_potential.toml")
ADDR_A, ADDR_B = "10.231.7.1", "10.231.7.2"


def sh(*cmd):
    return subprocess.run(cmd, capture_output=True, text=True)


@pytest.fixture(scope="module")
def hosts():
    tag = uuid.uuid4().hex[:6]
    a, b, va, vb = f"zsa{tag}", f"zsb{tag}", f"va{tag}", f"vb{tag}"
    steps = [["ip", "netns", "add", a], ["ip", "netns", "add", b],
             ["ip", "link", "add", va, "type", "veth", "peer", "name", vb],
             ["ip", "link", "set", va, "netns", a], ["ip", "link", "set", vb, "netns", b],
             ["ip", "-n", a, "addr", "add", f"{ADDR_A}/24", "dev", va],
             ["ip", "-n", b, "addr", "add", f"{ADDR_B}/24", "dev", vb],
             ["ip", "-n", a, "link", "set", va, "up"], ["ip", "-n", b, "link", "set", vb, "up"],
             ["ip", "-n", a, "link", "set", "lo", "up"], ["ip", "-n", b, "link", "set", "lo", "up"]]

    def cleanup():
        sh("ip", "netns", "del", a)
        sh("ip", "netns", "del", b)
    for cmd in steps:
        try:
            r = sh(*cmd)
        except FileNotFoundError as exc:
            cleanup()
            pytest.skip(f"network namespaces unavailable: {exc}")
        if r.returncode:
            cleanup()
            reason = f"network namespaces unavailable: `{' '.join(cmd)}`: {r.stderr.strip()}"
            print(reason)
            pytest.skip(reason)
    yield a, b, va, vb
    cleanup()


def run_split(hosts, out, *extra, port=17447, proto="tcp"):
    a, b, _, _ = hosts
    cli = [sys.executable, "-m", "zswarm.cli"]
    world = subprocess.Popen(["ip", "netns", "exec", a, *cli, "world", PAPER, "--listen",
                              f"{proto}/{ADDR_A}:{port}", "--out", out, "--run-id", "split",
                              "--no-replay", *extra],
                             cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    creds = os.path.join(out, "credentials")        # a closed run: the world writes it
    deadline = time.monotonic() + 60
    while not os.path.exists(creds) and time.monotonic() < deadline and world.poll() is None:
        time.sleep(0.02)
    robots = subprocess.run(["ip", "netns", "exec", b, *cli, "agents", PAPER, "--robots", "1,2,3",
                             "--connect", f"{proto}/{ADDR_A}:{port}", "--run-id", "split",
                             "--credentials", creds, *extra],
                            cwd=ROOT, capture_output=True, text=True, timeout=600)
    w_out, w_err = world.communicate(timeout=600)
    assert robots.returncode == 0, robots.stderr[-2000:]
    assert world.returncode == 0, w_err[-2000:]
    return load_summary(out)


def test_split_across_namespaces_equals_loopback(hosts, paper_potential_run, tmp_path):
    _, loop = paper_potential_run
    out = str(tmp_path / "split")
    s = run_split(hosts, out)
    ref = load_summary(loop)
    for key in ("status", "ticks", "arrival_time_s", "collisions", "formation_error_final_m",
                "min_obstacle_clearance_m", "final_states", "edge_lengths_final_m"):
        assert s[key] == ref[key], key
    with open(os.path.join(out, "trajectory.csv"), "rb") as x, \
            open(os.path.join(loop, "trajectory.csv"), "rb") as y:
        assert x.read() == y.read()


def test_mutual_tls_across_namespaces_equals_loopback(hosts, paper_potential_run, tmp_path):
    """The README's two-command TLS set-up, across the veth pair: certificates for the
    world's address, then the same trajectory bytes as on loopback."""
    certs = str(tmp_path / "certs")
    made = subprocess.run([sys.executable, "-m", "zswarm.cli", "certs", certs, "--world-host",
                           ADDR_A, "--robots", "1,2,3"], cwd=ROOT, capture_output=True, text=True)
    assert made.returncode == 0, made.stderr
    out = str(tmp_path / "mtls")
    s = run_split(hosts, out, "--tls", certs, port=17450, proto="tls")
    assert s["status"] == "arrived"
    _, loop = paper_potential_run
    with open(os.path.join(out, "trajectory.csv"), "rb") as x, \
            open(os.path.join(loop, "trajectory.csv"), "rb") as y:
        assert x.read() == y.read()


def test_rate_limited_link_still_completes_and_shows_in_pose_age(hosts, tmp_path):
    a, b, va, vb = hosts
    rt = ["--set", 'clock="realtime"', "--set", "max_time_s=4"]
    free = run_split(hosts, str(tmp_path / "free"), *rt, port=17448)
    for ns, dev in ((a, va), (b, vb)):
        r = sh("ip", "netns", "exec", ns, "tc", "qdisc", "add", "dev", dev, "root", "tbf",
               "rate", "300kbit", "burst", "3kb", "latency", "400ms")
        if r.returncode:
            pytest.skip(f"tc tbf unavailable: {r.stderr.strip()}")
    try:
        slow = run_split(hosts, str(tmp_path / "slow"), *rt, port=17449)
    finally:
        for ns, dev in ((a, va), (b, vb)):
            sh("ip", "netns", "exec", ns, "tc", "qdisc", "del", "dev", dev, "root")

    def transit(s):
        vals = sorted(v["transit_ms_p50"] for v in s["links"].values())
        return vals[len(vals) // 2]
    assert slow["status"] == "timeout" and slow["ticks"] == free["ticks"] == 80
    assert transit(slow) > transit(free) + 1.0
    print(json.dumps({"transit_ms_p50_free": transit(free), "transit_ms_p50_limited": transit(slow),
                      "late_share_free": free["realtime"]["late_command_share"],
                      "late_share_limited": slow["realtime"]["late_command_share"]}))
