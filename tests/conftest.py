import json
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENARIOS = os.path.join(ROOT, "scenarios")


def zswarm(*args, timeout=600, **kw):
    """Run the zswarm command as a user would (the installed entry point's module)."""
    return subprocess.run([sys.executable, "-m", "zswarm.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout, **kw)


def free_port():
    """A TCP port free on loopback now (for a server a test starts)."""
    from zswarm.protocol.session import free_port as free
    return free()


def package_copy(tmp_path, parts, files):
    """zswarm laid out as installed under tmp_path/tree, as a user extending it would: its
    top (scripts/) and each of ``parts`` ("agents", "protocol": their compiled modules too)
    copied, the other parts linked, and ``files`` ({path inside the package: text}) written.
    Returns the environment whose Python imports that copy."""
    import shutil
    pkg = tmp_path / "tree" / "zswarm"
    skip = shutil.ignore_patterns("__pycache__")
    shutil.copytree(os.path.join(ROOT, "scripts"), pkg, ignore=skip)
    for part in ("agents", "world", "protocol", "scenarios"):
        if part in parts:
            shutil.copytree(os.path.join(ROOT, part), pkg / part, ignore=skip)
        else:
            os.symlink(os.path.join(ROOT, part), pkg / part)
    for path, text in files.items():
        (pkg / path).write_text(text)
    return dict(os.environ, PYTHONPATH=str(tmp_path / "tree"))


def load_summary(run_dir):
    with open(os.path.join(run_dir, "summary.json"), encoding="utf-8") as fh:
        return json.load(fh)


def _shared_run(tmp_path_factory, name, *extra):
    out = str(tmp_path_factory.mktemp("runs") / name)
    proc = zswarm("run", os.path.join(SCENARIOS, f"{name}.toml"), "--out", out, *extra)
    return proc, out


@pytest.fixture(scope="session")
def paper_potential_run(tmp_path_factory):
    """One real run of the paper's first scenario, shared by every test that reads it."""
    return _shared_run(tmp_path_factory, "paper_potential")


@pytest.fixture(scope="session")
def paper_lphi_only_run(tmp_path_factory):
    return _shared_run(tmp_path_factory, "paper_lphi_only")


@pytest.fixture(scope="session")
def paper_leader_follower_run(tmp_path_factory):
    return _shared_run(tmp_path_factory, "paper_leader_follower")


def running_swarm(out, *args, scenario="paper_potential.toml", ticks=100):
    """Start `zswarm run` in the background, wait until it is past `ticks`, and return
    (process, world endpoint, run id) read from the world's log."""
    import re

    from tests.test_interrupt import wait_for_ticks
    run = subprocess.Popen([sys.executable, "-m", "zswarm.cli", "run",
                            os.path.join(SCENARIOS, scenario), "--out", out, *args],
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_ticks(out, ticks)
    with open(os.path.join(out, "logs", "world.log")) as fh:
        endpoint, run_id = re.search(r"listening on (\S+), run (\S+)", fh.read()).groups()
    return run, endpoint, run_id
