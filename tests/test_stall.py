"""Stalls said, not waited out (arrival.stall_s)."""
import math

import zswarm
from zswarm.world.progress import Progress


def test_progress_ends_a_run_that_stops_getting_anywhere_and_names_who_holds_still():
    p = Progress(stall_s=2.0, dt_s=0.1)
    def at(x2):
        return lambda: {1: (0.0, 0.0), 2: (x2, 0.0)}
    for tick in range(10):                              # getting closer: progress
        assert not p.observe(tick, 10.0 - tick, 1.0, at(5.0))
    for tick in range(10, 29):                          # 1.9 s without: not yet
        assert not p.observe(tick, 1.0, 1.0, at(5.0 + 0.1 * tick))
    assert p.observe(29, 1.0, 1.0, at(8.0))
    assert "robot 1 holds still" in p.reason and "since tick 9" in p.reason
    assert not Progress(stall_s=0.0, dt_s=0.1).observe(10**6, 1.0, 1.0, at(5.0))   # 0: never


def test_a_formation_held_in_front_of_an_obstacle_ends_stalled(tmp_path):
    """Two robots, the obstacle square on their route, no swirl: the gradient law holds
    them in front of it. The run says so after stall_s instead of running to max_time."""
    sc = {"name": "held", "dt_s": 0.05, "max_time_s": 300.0,
          "target": {"position_m": [20.0, 0.0]},
          "obstacles": [{"center_m": [8.0, 0.0], "radius_m": 2.5}],
          "robots": [{"id": 1, "start_m": [0.0, 0.75]}, {"id": 2, "start_m": [0.0, -0.75]}],
          "formation": {"shape": "line", "side_m": 1.5},
          "gains": {"obstacle_swirl": 0.0, "occlusion_m": 0.0, "obstacle_k": 6.0},
          "arrival": {"stall_s": 5.0}}
    import tomli_w
    path = tmp_path / "held.toml"
    path.write_text(tomli_w.dumps(sc))
    run = zswarm.run(zswarm.load_scenario(str(path)), str(tmp_path / "run"), in_process=True)
    s = run.summary
    assert s["status"] == "stalled" and s["sim_time_s"] < 60.0
    assert "hold still" in s["reason"] and s["collisions"] == []
    assert any(e["kind"] == "stalled" for e in s["events"])
    xs = [st["x_m"] for st in s["final_states"].values()]
    assert max(xs) < 8.0 - 2.5 and not math.isnan(sum(xs))     # in front of it
