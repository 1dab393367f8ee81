"""--zenoh-config: a user's standard JSON5 file under our settings, and the refusals."""
import ast
import json
import os

import pytest

from zswarm.protocol.session import SessionConfigError, client_config, merged_config


def write(tmp_path, text):
    p = tmp_path / "z.json5"
    p.write_text(text)
    return str(p)


def test_ours_fill_only_what_the_user_left_unset(tmp_path):
    path = write(tmp_path, '{ connect: { timeout_ms: 2500 }, transport: { link: { tx: { lease: 3000 } } } }')
    conf = client_config(["tcp/127.0.0.1:7447"], lease_ms=1000, path=path)
    assert json.loads(conf.get_json("mode")) == "client"
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert json.loads(conf.get_json("connect/timeout_ms")) == 2500          # the user's
    assert json.loads(conf.get_json("transport/link/tx/lease")) == 3000     # the user's
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False  # ours
    plain = client_config(["tcp/127.0.0.1:7447"], lease_ms=1000)
    assert json.loads(plain.get_json("transport/link/tx/lease")) == 1000


@pytest.mark.parametrize("role,text,message", [
    ("client", '{ mode: "peer", scouting: { gossip: { enabled: false } } }', "do not forward"),
    ("hub", '{ mode: "client" }', "must be a router"),
])
def test_configs_that_cannot_carry_the_swarm_are_refused(tmp_path, role, text, message):
    with pytest.raises(SessionConfigError, match=message) as err:
        merged_config(write(tmp_path, text), role, ["tcp/127.0.0.1:7447"])
    assert "\n" not in str(err.value)


def test_refusals_without_endpoints_and_unreadable_files(tmp_path):
    with pytest.raises(SessionConfigError, match="connect endpoints"):
        client_config([])
    with pytest.raises(SessionConfigError, match="--zenoh-config"):
        merged_config(write(tmp_path, "{ this is not json5"), "client", ["tcp/127.0.0.1:7447"])


def test_cli_refuses_a_bad_config_in_one_line(tmp_path):
    from tests.conftest import SCENARIOS, zswarm
    path = write(tmp_path, '{ mode: "peer", scouting: { gossip: { enabled: false } } }')
    proc = zswarm("run", f"{SCENARIOS}/paper_potential.toml", "--out", str(tmp_path / "x"),
                  "--zenoh-config", path)
    assert proc.returncode == 2 and "do not forward" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


# --- Zenoh's thread layout (protocol.session.use_runtime_layout) ------------------------
CLIENT_THREADS = r"""
import os, sys, time, zenoh
from zswarm.protocol.session import client_config
with zenoh.open(client_config([sys.argv[1]])) as s:
    time.sleep(0.3)
    print(sorted({open(f"/proc/self/task/{t}/comm").read().strip().split("-")[0]
                  for t in os.listdir("/proc/self/task")}))
"""


@pytest.mark.parametrize("env, receiving_threads", [
    ({}, False),                                         # ours: rx handed over to app
    ({"ZENOH_RUNTIME": "(rx: (worker_threads: 2))"}, True),   # the user's layout is kept
])
def test_a_client_runs_its_receiving_tasks_on_the_app_thread(env, receiving_threads):
    import os
    import subprocess
    import sys

    import zenoh

    from zswarm.protocol.session import free_tcp_endpoint, hub_config
    ep = free_tcp_endpoint()
    with zenoh.open(hub_config([ep])):
        child_env = {k: v for k, v in os.environ.items() if k != "ZENOH_RUNTIME"} | env
        out = subprocess.run([sys.executable, "-c", CLIENT_THREADS, ep], env=child_env,
                             capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    names = ast.literal_eval(out.stdout.strip().splitlines()[-1])
    assert "app" in names and "tx" in names          # a session opened, with a link
    assert ("rx" in names) is receiving_threads


def test_the_hub_keeps_zenohs_layout_even_when_it_inherits_the_clients(monkeypatch):
    from zswarm.protocol.session import CLIENT_RUNTIME, use_runtime_layout
    monkeypatch.setenv("ZENOH_RUNTIME", CLIENT_RUNTIME)     # from the launcher, a client
    use_runtime_layout("hub")
    assert "ZENOH_RUNTIME" not in os.environ
    use_runtime_layout("client")
    assert os.environ["ZENOH_RUNTIME"] == CLIENT_RUNTIME
    monkeypatch.setenv("ZENOH_RUNTIME", "(app: (worker_threads: 2))")
    use_runtime_layout("hub")
    use_runtime_layout("client")
    assert os.environ["ZENOH_RUNTIME"] == "(app: (worker_threads: 2))"


def test_a_config_cannot_weaken_a_closed_run_silently(tmp_path):
    """Under --tls every endpoint of the merged config must be TLS (a --zenoh-config that
    adds a plain TCP listener used to pass: the check read the flags only); a closed run's
    sessions must be clients of the router (peers with gossip pass its access policy by)."""
    from tests.conftest import SCENARIOS, zswarm
    from zswarm.protocol import security
    from zswarm.protocol.session import hub_config
    path = write(tmp_path, '{ listen: { endpoints: ["tls/127.0.0.1:7447", "tcp/0.0.0.0:7448"] } }')
    conf = hub_config(["tls/127.0.0.1:7447"], path)
    with pytest.raises(security.CredentialsError,
                       match="the merged config's listen endpoints must be tls/HOST:PORT endpoints, "
                             "got tcp/0.0.0.0:7448"):
        security.tls_hub(conf, str(tmp_path), ["tls/127.0.0.1:7447"])
    peer = write(tmp_path, '{ mode: "peer", scouting: { gossip: { enabled: true } } }')
    with pytest.raises(security.CredentialsError, match="mode 'peer' in a closed run"):
        security.secure_client(client_config(["tcp/127.0.0.1:7447"], path=peer),
                               security.make_bundle("x", [1]), "robot1")
    proc = zswarm("run", f"{SCENARIOS}/paper_potential.toml", "--out", str(tmp_path / "x"),
                  "--zenoh-config", peer)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "mode 'peer' in a closed run" in proc.stderr and not (tmp_path / "x").exists()
