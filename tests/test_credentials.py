"""A secret per robot: a run's credentials/ holds one file per robot with that robot's
secret alone, readable by its owner only; a robot given another robot's file is refused
before it connects."""
import json
import os
import stat
import subprocess
import sys

from conftest import ROOT, SCENARIOS, zswarm

PAPER = os.path.join(SCENARIOS, "paper_potential.toml")


def test_each_robot_file_holds_its_own_secret_only(tmp_path):
    out = tmp_path / "run"
    proc = zswarm("run", PAPER, "--out", str(out), "--set", "max_time_s=1", "--no-replay",
                  "--no-figures")
    assert proc.returncode == 0, proc.stderr[-2000:]
    creds = out / "credentials"
    assert sorted(os.listdir(creds)) == ["launcher.json", "robot-1.json", "robot-2.json",
                                         "robot-3.json", "world.json"]
    assert stat.S_IMODE(os.stat(creds).st_mode) == 0o700
    world = json.loads((creds / "world.json").read_text())
    assert set(world["users"]) == {"robot1", "robot2", "robot3", "launcher"}
    for name in os.listdir(creds):
        assert stat.S_IMODE(os.stat(creds / name).st_mode) == 0o600
        if name.startswith("robot-"):
            own = json.loads((creds / name).read_text())
            user = "robot" + name[len("robot-"):-len(".json")]
            assert own == {"run_id": world["run_id"], "users": {user: world["users"][user]},
                           "zids": {user: world["zids"][user]}}
    assert json.loads((creds / "launcher.json").read_text())["users"].keys() == {"launcher"}
    assert not (out / "credentials.json").exists()


def test_a_robot_given_another_robots_file_is_refused_in_one_line(tmp_path):
    out = tmp_path / "run"
    assert zswarm("run", PAPER, "--out", str(out), "--set", "max_time_s=1", "--no-replay",
                  "--no-figures").returncode == 0
    robot = subprocess.run([sys.executable, "-m", "zswarm.cli", "agent", PAPER, "--robot", "1",
                            "--connect", "tcp/127.0.0.1:9", "--credentials",
                            str(out / "credentials" / "robot-2.json")], cwd=ROOT,
                           capture_output=True, text=True, timeout=60)
    errors = [ln for ln in robot.stderr.splitlines() if ln.startswith("robot 1: error:")]
    assert robot.returncode != 0 and len(errors) == 1, robot.stderr[-2000:]
    assert "holds no secret for 'robot1'" in errors[0] and "robot2" in errors[0]
    missing = subprocess.run([sys.executable, "-m", "zswarm.cli", "agents", PAPER, "--robots", "1,4",
                              "--connect", "tcp/127.0.0.1:9", "--credentials",
                              str(out / "credentials")], cwd=ROOT, capture_output=True, text=True,
                             timeout=60)
    assert missing.returncode == 2 and "no robot has id 4" in missing.stderr


def test_no_password_file_stays_after_the_world_is_killed(tmp_path):
    """The router's password dictionary (a private temporary file) is removed as soon as
    the router has read it: a world SIGKILLed mid-run leaves none behind."""
    import signal
    import time
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp))
    out = tmp_path / "run"
    run = subprocess.Popen([sys.executable, "-m", "zswarm.cli", "run", PAPER, "--out", str(out),
                            "--no-replay", "--no-figures", "--set", "max_time_s=600",
                            "--set", "target.position_m=[1000,1000]"], cwd=ROOT, env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (out / "trajectory.csv").exists():
        time.sleep(0.05)
    time.sleep(1.0)                                   # the run is stepping
    worlds = subprocess.run(["pgrep", "-f", f"zswarm.world.entry --scenario {out}"],
                            capture_output=True, text=True).stdout.split()
    assert worlds, "no world process found"
    for pid in worlds:
        os.kill(int(pid), signal.SIGKILL)
    run.communicate(timeout=120)
    assert not [p for p in os.listdir(tmp) if p.startswith("zswarm-users-")], os.listdir(tmp)


def test_under_tls_every_identity_is_bound_to_a_certificate_name():
    """The access policy of a closed run over mutual TLS asks each subject for its
    certificate's common name, the launcher's too (a name zswarm certs issues to no one:
    no session can take the launcher's role there); without TLS, for none."""
    from zswarm.protocol import security
    from zswarm.protocol.keys import Keys
    bundle = security.make_bundle("acl", [1, 2])
    tls = security.access_policy(Keys("acl"), [1, 2], bundle["zids"], certificates=True)
    names = {s["id"]: s.get("cert_common_names") for s in tls["subjects"]}
    assert names == {"robot1": ["robot1"], "robot2": ["robot2"], "launcher": ["launcher"]}
    plain = security.access_policy(Keys("acl"), [1, 2], bundle["zids"], certificates=False)
    assert all("cert_common_names" not in s for s in plain["subjects"])
    assert all(s["zids"] == [bundle["zids"][s["id"]]] for s in tls["subjects"])


def test_each_start_of_a_world_has_its_own_run_id():
    """Every key carries the run id, and zswarm world draws a new one at each start: a
    message captured in one run is on keys the next run's world never subscribes to.
    Robots take the id from their credentials (or --run-id); an open run's must be told."""
    from zswarm.launching.hosts import agents_run_id, world_run_id
    from zswarm.launching.options import UsageError
    from zswarm.protocol import scenario as scn
    from zswarm.protocol.keys import Keys
    sc = scn.load(PAPER)
    ids = {world_run_id(sc, None) for _ in range(20)}
    assert len(ids) == 20 and all(i.startswith("paper_potential-") for i in ids)
    a, b = sorted(ids)[:2]
    assert Keys(a).cmd(1) != Keys(b).cmd(1) and not Keys(b).cmd_all.startswith(Keys(a).base)
    assert world_run_id(sc, "mine") == "mine"
    import pytest
    with pytest.raises(UsageError, match="give the run id the world printed"):
        agents_run_id(None, {})
    assert agents_run_id("given", {}) == "given"


def test_the_password_dictionary_is_on_no_disk_once_the_config_holds_it(tmp_path, monkeypatch):
    """secure_hub's dictionary is read through an open descriptor of an unlinked file: a
    world killed at any moment of its start-up, before its router has opened, leaves no
    secret behind (the file used to stay until the router had read it)."""
    import tempfile

    import zenoh

    from zswarm.protocol import security
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    bundle = security.make_bundle("disk", [1, 2])
    path = security.secure_hub(zenoh.Config(), bundle, [1, 2])
    assert os.listdir(tmp_path) == []
    with open(path, encoding="utf-8") as fh:
        assert sorted(fh.read().splitlines()) == sorted(f"{u}:{p}" for u, p in bundle["users"].items())
    security.forget(path)
    assert not os.path.exists(path)


def test_an_open_world_listening_beyond_loopback_says_so_once(tmp_path):
    """`zswarm world --open` on an address other hosts reach warns once; on loopback, or
    closed, it does not."""
    from tests.conftest import free_port, zswarm
    from zswarm.protocol.session import beyond_loopback
    assert beyond_loopback(["tcp/0.0.0.0:7447", "tcp/127.0.0.1:7447", "tcp/localhost:1",
                            "tls/192.168.1.5:7447", "tcp/[::1]:7447"]) == ["tcp/0.0.0.0:7447",
                                                                           "tls/192.168.1.5:7447"]
    said = []
    for k, (where, extra) in enumerate(((f"tcp/0.0.0.0:{free_port()}", ["--open"]),
                                        (f"tcp/127.0.0.1:{free_port()}", ["--open"]),
                                        (f"tcp/0.0.0.0:{free_port()}", []))):
        proc = zswarm("world", PAPER, "--listen", where, "--out", str(tmp_path / f"w{k}"), *extra,
                      "--set", "runtime.ready_timeout_s=0.5", "--no-replay", timeout=120)
        assert proc.returncode == 1, proc.stderr[-2000:]          # no robot ever came
        said.append([ln for ln in proc.stderr.splitlines() if "beyond loopback" in ln])
    assert len(said[0]) == 1 and said[0][0].startswith("zswarm: warning: an open run listening beyond "
                                                        "loopback (tcp/0.0.0.0:")
    assert "any host that reaches it can publish as any robot" in said[0][0]
    assert said[1] == [] and said[2] == []
