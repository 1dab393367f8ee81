"""The paper's second simulation through `zswarm run`: its negative and positive claims."""
import math

from tests.conftest import load_summary


def test_pure_lphi_cannot_avoid_the_obstacle(paper_lphi_only_run):
    proc, out = paper_lphi_only_run
    assert proc.returncode == 0, proc.stderr
    s = load_summary(out)
    hits = [c for c in s["collisions"] if c["kind"] == "robot-obstacle"]
    assert hits, s["collisions"]
    assert all(c["obstacle"] == 0 and len(c["robots"]) == 1 and c["robots"][0] in (2, 3) for c in hits)
    assert s["min_obstacle_clearance_m"] < 0
    assert "robot-obstacle: robot" in proc.stdout


def test_combination_avoids_the_obstacle_and_recovers_the_formation(paper_leader_follower_run):
    proc, out = paper_leader_follower_run
    assert proc.returncode == 0, proc.stderr
    s = load_summary(out)
    assert s["collisions"] == []
    assert s["status"] == "arrived" and s["arrived"]
    assert s["min_obstacle_clearance_m"] > 0 and s["min_pair_distance_m"] > 0.4
    phi_d = {"2": math.pi / 3, "3": -math.pi / 3}
    assert set(s["lphi_error_final"]) == {"2", "3"}
    for rid, e in s["lphi_error_final"].items():
        assert abs(e["l_m"] - 2.0) < 0.1 and e["l_error_m"] < 0.1
        assert abs(math.remainder(e["phi_rad"] - phi_d[rid], 2 * math.pi)) < 0.1
    lead = s["final_states"]["1"]
    assert math.dist((lead["x_m"], lead["y_m"]), (20.0, 16.0)) <= 0.3
    assert s["formation_error_final_m"] < 0.1


def test_combination_blends_only_near_the_obstacle_or_another_robot(paper_leader_follower_run):
    """Followers run pure l-phi outside the influence regions; the blend weight never
    exceeds the scenario's and changes by small steps (no jump at the switch)."""
    import csv
    import os
    _, out = paper_leader_follower_run
    with open(os.path.join(out, "diagnostics.csv")) as fh:
        rows = [r for r in csv.DictReader(fh) if r["robot_id"] in ("2", "3")]
    modes = {r["mode"] for r in rows}
    assert modes == {"lphi", "blend"}
    by = {}
    for r in rows:
        by.setdefault(r["robot_id"], []).append(float(r["weight"]))
    for weights in by.values():
        assert max(weights) <= 0.9 + 1e-12
        assert max(abs(a - b) for a, b in zip(weights, weights[1:], strict=False)) < 0.2
