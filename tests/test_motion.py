"""Motion quality in the summary: path length, reversals (episodes of v < 0) and the
largest jerk per robot, checked against the trajectory file of the same real run."""
import csv
import math
import os

from conftest import SCENARIOS, load_summary


def rows_by_robot(out):
    by = {}
    with open(os.path.join(out, "trajectory.csv"), encoding="utf-8") as fh:
        for r in csv.DictReader(fh):
            by.setdefault(r["robot_id"], []).append(r)
    return by


def test_path_length_and_jerk_match_the_trajectory(paper_potential_run):
    _, out = paper_potential_run
    s = load_summary(out)
    motion = s["motion"]
    by = rows_by_robot(out)
    for rid, rows in by.items():
        xy = [(float(r["x_m"]), float(r["y_m"])) for r in rows]
        final = s["final_states"][rid]
        xy.append((final["x_m"], final["y_m"]))        # the rows hold the state before each step
        assert math.isclose(motion["path_length_m"][rid],
                            sum(math.dist(a, b) for a, b in zip(xy, xy[1:], strict=False)), rel_tol=1e-9)
        alpha = [float(r["alpha"]) for r in rows]
        jerk = max(abs(b - a) for a, b in zip(alpha, alpha[1:], strict=False)) / 0.05
        assert math.isclose(motion["max_jerk_mps3"][rid], jerk, rel_tol=1e-9)
    assert set(motion["reversals"].values()) == {0}        # law (11) never backs up here


def test_leader_follower_reversals_are_counted(paper_leader_follower_run):
    proc, out = paper_leader_follower_run
    motion = load_summary(out)["motion"]
    by = rows_by_robot(out)
    for rid, rows in by.items():
        v = [float(r["v_mps"]) for r in rows[1:]]
        episodes = sum(1 for a, b in zip([0.0] + v, v, strict=False) if b < -0.01 <= a)
        assert motion["reversals"][rid] == episodes, rid
    assert motion["reversals"]["1"] == 0 and motion["reversals"]["2"] >= 1   # followers back up
    assert "motion: path" in proc.stdout and "reversals: robot 2" in proc.stdout


def test_followers_that_never_reverse_keep_the_formation_and_clear_the_obstacle(
        paper_leader_follower_run, tmp_path):
    """zswarm's default floor (gains.lphi_min_speed_mps = 0; the paper file sets -1.5):
    the same combination with no episode of v < 0, still collision-free and exact."""
    import zswarm
    paper = load_summary(paper_leader_follower_run[1])
    run = zswarm.run(os.path.join(SCENARIOS, "paper_leader_follower.toml"), tmp_path / "floor",
                     overrides=["gains.lphi_min_speed_mps=0"], in_process=True)
    s = run.summary
    assert paper["motion"]["reversals"]["2"] >= 1                      # the paper's law backs up
    assert all(n == 0 for n in s["motion"]["reversals"].values())
    assert min(s["motion"]["min_speed_mps"].values()) >= 0.0
    assert s["arrived"] and s["collisions"] == []
    assert s["min_obstacle_clearance_m"] >= paper["min_obstacle_clearance_m"]
    assert s["formation_error_final_m"] < 0.02
    assert all(e["l_error_m"] < 0.01 and e["phi_error_rad"] < 0.01 for e in s["lphi_error_final"].values())
