"""The paper's first scenario through `zswarm run`, real processes over loopback Zenoh."""
import math
import os

from tests.conftest import SCENARIOS, load_summary, zswarm
from zswarm import centralized
from zswarm.protocol import scenario as scn
from zswarm.world.record import read_trajectory


def test_paper_potential_arrives_in_formation(paper_potential_run):
    proc, out = paper_potential_run
    assert proc.returncode == 0, proc.stderr
    s = load_summary(out)
    assert s["status"] == "arrived" and s["arrived"] is True
    assert s["collisions"] == []
    sides = s["edge_lengths_final_m"]
    assert len(sides) == 3 and all(abs(v - 3.0) < 0.1 for v in sides.values()), sides
    assert s["formation_error_final_m"] < 0.1
    assert s["orientation_error_final_rad"] is not None and s["orientation_error_final_rad"] < 0.05
    assert s["min_obstacle_clearance_m"] > 0
    centroid = [sum(st[k] for st in s["final_states"].values()) / 3 for k in ("x_m", "y_m")]
    assert math.dist(centroid, [25.0, 20.0]) <= 0.3


def test_one_process_per_robot_all_exited_cleanly(paper_potential_run):
    _, out = paper_potential_run
    procs = load_summary(out)["processes"]
    assert set(procs) == {"world", "robot-1", "robot-2", "robot-3"}
    pids = {p["pid"] for p in procs.values()}
    assert len(pids) == 4 and os.getpid() not in pids
    assert all(p["exit_code"] == 0 for p in procs.values()), procs
    for p in procs.values():                    # no process left behind
        assert not os.path.exists(f"/proc/{p['pid']}") or _zombie(p["pid"])


def test_the_steady_state_window_starts_after_the_first_report_flush(paper_potential_run):
    """summary.steady (what zswarm bench compares with its plain loop): from the tick after
    every robot's first report to the end, its CPU a part of the whole run's."""
    _, out = paper_potential_run
    s = load_summary(out)
    steady, flush = s["steady"], 100            # runtime.flush_every_ticks' default
    assert steady["from_tick"] == flush and steady["ticks"] == s["ticks"] - flush
    assert 0 < steady["tick_ms"] and 0 < steady["cpu_ms_per_robot_tick"]
    window_cpu = steady["cpu_ms_per_robot_tick"] * steady["ticks"] * 3
    assert window_cpu < s["cpu"]["ms_per_robot_tick"] * s["ticks"] * 3


def _zombie(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] == "Z"
    except OSError:
        return True


def test_run_directory_is_whole(paper_potential_run):
    proc, out = paper_potential_run
    for name in ("scenario.toml", "summary.json", "trajectory.csv", "logs/world.log",
                 "logs/robot-1.log"):
        assert os.path.getsize(os.path.join(out, name)) > 0, name
    rows = read_trajectory(os.path.join(out, "trajectory.csv"))
    s = load_summary(out)
    assert len(rows) == 3 * s["ticks"]
    assert scn.load(os.path.join(out, "scenario.toml"))["name"] == "paper_potential"
    assert "status: arrived" in proc.stdout and out in proc.stdout


def test_distributed_run_equals_in_process_reference_bit_for_bit(paper_potential_run):
    """Lockstep is deterministic: the four processes over Zenoh produce exactly the
    trajectory of the same cores stepped in one process."""
    _, out = paper_potential_run
    rows = read_trajectory(os.path.join(out, "trajectory.csv"))
    sc = scn.load(os.path.join(out, "scenario.toml"))
    ref = []

    def on_tick(world, states, cmds, a, b, events):
        for k, st in enumerate(states):
            ref.append((st.tick, st.robot_id, st.kin.x_m, st.kin.y_m, st.kin.theta_rad, float(a[k])))
    world, _ = centralized.run(sc, on_tick=on_tick)
    got = [(r["tick"], r["robot_id"], r["x_m"], r["y_m"], r["theta_rad"], r["alpha"]) for r in rows]
    assert got == ref


def test_bad_scenario_key_is_one_line_exit_2(tmp_path):
    out = tmp_path / "bad"
    proc = zswarm("run", os.path.join(SCENARIOS, "paper_potential.toml"), "--out", str(out),
                  "--set", "gains.k99=1")
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert "unknown key 'gains.k99'" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()                       # nothing was started or written


def test_existing_run_directory_is_refused(tmp_path):
    out = tmp_path / "full"
    out.mkdir()
    (out / "keep.txt").write_text("data")
    proc = zswarm("run", os.path.join(SCENARIOS, "paper_potential.toml"), "--out", str(out))
    assert proc.returncode == 2 and "--overwrite" in proc.stderr
    assert (out / "keep.txt").read_text() == "data"
