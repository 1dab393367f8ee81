"""Thirty robot processes, launched at once, crossing a field of obstacles in a grid, one of
them in the middle of the route (swarm_30_obstacle: the grid splits around it and closes)."""
import os

from tests.conftest import SCENARIOS, load_summary, zswarm


def test_thirty_robots_join_pass_an_obstacle_on_their_route_and_arrive(tmp_path):
    out = str(tmp_path / "swarm30")
    proc = zswarm("run", os.path.join(SCENARIOS, "swarm_30_obstacle.toml"), "--out", out, "--no-figures",
                  "--no-replay", timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "all 31 processes ready" in proc.stderr
    s = load_summary(out)
    assert len({p["pid"] for p in s["processes"].values()}) == 31
    assert all(p["exit_code"] == 0 for p in s["processes"].values())
    assert s["status"] == "arrived"
    assert s["collisions"] == [] and s["min_obstacle_clearance_m"] > 0.05
    assert s["formation_error_final_m"] < 0.1 and s["shape_error_final_m"] < 0.1
    # neighbour-limited traffic: each robot hears a few neighbours, not all 29
    per_robot = {}
    for key in s["links"]:
        src, dst = key.split("->")
        per_robot[dst] = per_robot.get(dst, 0) + 1
    assert len(per_robot) == 30 and max(per_robot.values()) <= 12
    # no first message lost: every pose a robot waited for, from tick 0, arrived
    assert all(link["sent"] == link["delivered"] >= s["ticks"] - 1 for link in s["links"].values())
