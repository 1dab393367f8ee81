"""Sweeps on a real Dask distributed cluster started here on loopback: a scheduler and two
workers (separate processes), each run a task that launches its swarm on its worker."""
import csv
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.conftest import ROOT, SCENARIOS, free_port, zswarm
from zswarm.world import procstat

distributed = pytest.importorskip("distributed")


def cmdline(pid):
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            return fh.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


class Cluster:
    def __init__(self, tmp):
        self.address = f"tcp://127.0.0.1:{free_port()}"
        port = self.address.rsplit(":", 1)[1]
        # a worker lost mid-run fails its tasks at once (Dask's default runs them again
        # elsewhere, up to 3 times)
        env = dict(os.environ, DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES="0")
        self.logs = open(os.path.join(tmp, "dask.log"), "w")
        self.scheduler = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
             "--port", port, "--dashboard-address", "127.0.0.1:0"],
            env=env, stdout=self.logs, stderr=subprocess.STDOUT)
        self.workers = [self.start_worker(k) for k in range(2)]
        self.wait_for(2)

    def start_worker(self, k):
        return subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", self.address,
                                 "--nthreads", "1", "--no-nanny", "--name", f"w{k}-{time.time_ns()}",
                                 "--dashboard-address", "127.0.0.1:0"],
                                cwd=ROOT, stdout=self.logs, stderr=subprocess.STDOUT)

    def wait_for(self, n):
        with distributed.Client(self.address, timeout="30s", set_as_default=False) as c:
            c.wait_for_workers(n, timeout=60)

    def close(self):
        for p in [*self.workers, self.scheduler]:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in [*self.workers, self.scheduler]:
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.kill()
        self.logs.close()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(str(tmp_path_factory.mktemp("dask")))
    yield c
    c.close()


def sweep_file(tmp_path, max_time_s, seeds=2):
    path = tmp_path / "sweep.toml"
    path.write_text(f'base = "{os.path.join(SCENARIOS, "paper_potential.toml")}"\n'
                    f'seeds = {seeds}\nset = ["max_time_s={max_time_s}"]\n'
                    '[grid]\n"network.loss" = [0.0, 0.2]\n')
    return str(path)


def rows(out):
    """results.csv without its wall-clock column."""
    with open(os.path.join(out, "results.csv"), newline="") as fh:
        return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in csv.DictReader(fh)]


def trajectories(out):
    runs = os.path.join(out, "runs")
    got = {}
    for name in sorted(os.listdir(runs)):
        with open(os.path.join(runs, name, "trajectory.csv"), "rb") as fh:
            got[name] = fh.read()
    return got


def test_a_dask_sweep_gives_the_local_sweeps_rows_and_bytes(cluster, tmp_path):
    sw = sweep_file(tmp_path, 5, seeds=1)
    local, remote, back = (str(tmp_path / n) for n in ("local", "dask", "collected"))
    assert zswarm("sweep", sw, "--out", local).returncode == 0
    proc = zswarm("sweep", sw, "--out", remote, "--scheduler", cluster.address)
    assert proc.returncode == 0, proc.stderr
    assert "2 workers, 2 threads" in proc.stderr
    proc = zswarm("sweep", sw, "--out", back, "--scheduler", cluster.address, "--collect")
    assert proc.returncode == 0, proc.stderr
    assert len(rows(local)) == 2 and all(r["status"] == "timeout" for r in rows(local))
    assert rows(remote) == rows(local) == rows(back)
    assert trajectories(remote) == trajectories(local) == trajectories(back)
    assert not [n for n in os.listdir(os.path.join(remote, "runs")) if n.startswith(".")]


def test_a_worker_killed_mid_run_fails_only_its_run_and_resume_completes_it(cluster, tmp_path):
    sw = sweep_file(tmp_path, 30, seeds=1)
    out = str(tmp_path / "dask")
    args = [sys.executable, "-m", "zswarm.cli", "sweep", sw, "--out", out, "--scheduler", cluster.address]
    sweep = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    victim = None
    try:
        deadline = time.monotonic() + 120
        while victim is None and time.monotonic() < deadline:       # a worker mid-run
            for w in cluster.workers:
                if w.poll() is None and any("zswarm.world.entry" in cmdline(p)
                                            for p in procstat.descendants(w.pid)):
                    victim = w
                    break
            time.sleep(0.2)
        assert victim is not None, "no worker ever ran a swarm"
        time.sleep(1.0)
        victim.kill()
        _, err = sweep.communicate(timeout=300)
    finally:
        if sweep.poll() is None:
            sweep.kill()
    assert sweep.returncode == 0, err
    got = rows(out)
    failed = [r for r in got if r["status"] == "failed"]
    # its run, and the other if Dask had queued both on it (it places tasks as it likes)
    assert len(got) == 2 and 1 <= len(failed) <= 2, "\n".join(r["reason"][:300] for r in failed)
    assert all("the Dask worker running it died (KilledWorker" in r["reason"] for r in failed)
    cluster.workers.remove(victim)
    cluster.workers.append(cluster.start_worker(2))
    cluster.wait_for(2)
    proc = zswarm("sweep", sw, "--out", out, "--scheduler", cluster.address)
    assert proc.returncode == 0, proc.stderr
    n = len(failed)
    assert f"{2 - n} already done, {n} to run ({n} failed or unfinished before: run again)" in proc.stderr
    assert [r["status"] for r in rows(out)] == ["timeout"] * 2
    assert not [n for n in os.listdir(os.path.join(out, "runs")) if n.startswith(".")]


def test_an_unreachable_scheduler_is_one_line(tmp_path):
    sw = sweep_file(tmp_path, 5)
    proc = zswarm("sweep", sw, "--out", str(tmp_path / "x"), "--scheduler",
                  f"tcp://127.0.0.1:{free_port()}", timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert "could not reach the Dask scheduler" in lines[-1] and "Traceback" not in proc.stderr


def test_collect_without_a_scheduler_is_refused(tmp_path):
    proc = zswarm("sweep", sweep_file(tmp_path, 5), "--out", str(tmp_path / "x"), "--collect")
    assert proc.returncode == 2 and "--collect goes with --scheduler" in proc.stderr
