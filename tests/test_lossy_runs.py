"""Lockstep determinism with link faults on, through real processes."""
import os

import pytest

from tests.conftest import SCENARIOS, load_summary, zswarm
from zswarm import centralized
from zswarm.protocol import scenario as scn

FAULTS = ["--set", "network.loss=0.2", "--set", "network.delay_ms=100",
          "--set", "network.jitter_ms=60", "--set", "network.reorder=true",
          "--set", "network.duplicate=0.05", "--set", "max_time_s=12", "--no-figures", "--quiet"]


@pytest.fixture(scope="module")
def lossy_runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("lossy")
    runs = {}
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        out = str(base / name)
        proc = zswarm("run", os.path.join(SCENARIOS, "paper_leader_follower.toml"), "--out", out,
                      "--seed", str(seed), *FAULTS)
        assert proc.returncode == 0, proc.stderr
        runs[name] = out
    return runs


def traj(out):
    with open(os.path.join(out, "trajectory.csv"), "rb") as fh:
        return fh.read()


def test_same_seed_same_bytes_other_seed_differs(lossy_runs):
    assert traj(lossy_runs["a"]) == traj(lossy_runs["b"])
    assert traj(lossy_runs["a"]) != traj(lossy_runs["c"])


def test_links_are_counted_in_the_summary(lossy_runs):
    s = load_summary(lossy_runs["a"])
    assert set(s["links"]) == {"1->2", "1->3", "2->1", "2->3", "3->1", "3->2"}
    for link in s["links"].values():
        assert link["sent"] == link["delivered"] + link["dropped"]
        assert link["sent"] >= s["ticks"] - 1
        assert 0.1 < link["dropped"] / link["sent"] < 0.3
        assert link["duplicated"] > 0
        assert 100.0 <= link["delay_ms_mean"] <= 200.0       # 100 ms + up to 60 ms, rounded up
        assert link["age_ms_p50"] >= 150.0 and link["age_ms_p99"] >= link["age_ms_p50"]
    assert 0.1 < s["drop_ratio"] < 0.3


def test_lossy_distributed_run_equals_in_process_reference(lossy_runs):
    out = lossy_runs["a"]
    sc = scn.load(os.path.join(out, "scenario.toml"))
    world, _ = centralized.run(sc)
    s = load_summary(out)
    assert world.final_states() == s["final_states"]
    assert world.tick == s["ticks"]


WALL_CLOCK = {"wall_time_s", "loop_wall_s", "ticks_per_wall_s", "cpu", "steady", "memory", "processes",
              "robots_rss_peak_mb",
              "run_id", "recording_id", "versions"}


def test_equal_runs_give_equal_summaries_apart_from_wall_clock_fields(lossy_runs):
    """The link counters, pose ages and everything else of two equal lockstep runs agree
    exactly: a robot counts the poses of ticks before the one it decides, and its final
    report all of them, never 'whatever has arrived'."""
    a, b = load_summary(lossy_runs["a"]), load_summary(lossy_runs["b"])
    assert set(a) == set(b) and WALL_CLOCK <= set(a)
    for key in sorted(set(a) - WALL_CLOCK):
        assert a[key] == b[key], key
    assert all(link["sent"] == a["ticks"] for link in a["links"].values())   # every pose of the run
