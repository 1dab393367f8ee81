"""The replay (.rrd) read back, its determinism, `zswarm replay --check` and the figures."""
import csv
import os
import shutil
import struct
import subprocess
import sys

import rerun as rr

from tests.conftest import SCENARIOS, load_summary, zswarm


def read_rrd(path):
    rows, texts, ids = {}, [], []
    reader = rr.chunk.RrdReader(path)
    for chunk in reader.stream():
        batch = chunk.to_record_batch()
        if "tick" in batch.schema.names:
            rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
        if chunk.entity_path == "/events":
            texts += [t for ts in batch.column("TextLog:text").to_pylist() for t in ts]
    ids = [r.recording_id for r in reader.recordings()]
    return rows, texts, ids


def test_rrd_holds_every_robot_every_tick_and_the_events(paper_lphi_only_run):
    _, out = paper_lphi_only_run
    s = load_summary(out)
    rows, texts, ids = read_rrd(os.path.join(out, "replay.rrd"))
    assert ids == [s["recording_id"]]
    for rid in ("1", "2", "3"):
        assert rows[f"/map/robots/{rid}"] == s["ticks"]
        assert rows[f"/series/speed/{rid}"] == s["ticks"]
    # the force F_i is the robot's third arrow (no entity of its own): the leader's reported force
    arrows = {}
    for chunk in rr.chunk.RrdReader(os.path.join(out, "replay.rrd")).stream():
        if chunk.entity_path == "/map/robots/1" and chunk.num_rows:
            batch = chunk.to_record_batch()
            if "Arrows2D:vectors" in batch.schema.names:
                arrows.update(zip(batch.column("tick").to_pylist(),
                                  batch.column("Arrows2D:vectors").to_pylist(), strict=True))
    assert len(arrows) == s["ticks"] and all(len(a) == 3 for a in arrows.values())
    with open(os.path.join(out, "diagnostics.csv"), newline="") as fh:
        force = {int(r["tick"]): (float(r["force_x"]), float(r["force_y"]))
                 for r in csv.DictReader(fh) if r["robot_id"] == "1" and r["active"] == "1"}
    assert len(force) > s["ticks"] // 2
    for tick, (fx, fy) in force.items():
        assert abs(arrows[tick][2][0] - fx) <= 1e-5 * max(1.0, abs(fx))
        assert abs(arrows[tick][2][1] - fy) <= 1e-5 * max(1.0, abs(fy))
    assert "/series/lyapunov" not in rows      # eq. (12) is not the l-phi law's function
    collisions = [t for t in texts if t.startswith("collision:")]
    assert len(collisions) == len(s["collisions"]) >= 1
    assert any("arrival" in t for t in texts) == s["arrived"]


def rerun_cli():
    exe = shutil.which("rerun", path=os.path.dirname(sys.executable)) or shutil.which("rerun")
    assert exe, "the rerun CLI ships with rerun-sdk"
    return exe


def test_equal_runs_give_equal_recordings(paper_potential_run, tmp_path):
    _, first = paper_potential_run
    second = str(tmp_path / "again")
    proc = zswarm("run", os.path.join(SCENARIOS, "paper_potential.toml"), "--out", second,
                  "--no-figures", "--quiet")
    assert proc.returncode == 0, proc.stderr
    cmp = subprocess.run([rerun_cli(), "rrd", "compare", os.path.join(first, "replay.rrd"),
                          os.path.join(second, "replay.rrd")], capture_output=True, text=True)
    assert cmp.returncode == 0, cmp.stderr[-2000:]
    assert load_summary(first)["recording_id"] != load_summary(second)["recording_id"]
    with open(os.path.join(first, "trajectory.csv"), "rb") as a, \
            open(os.path.join(second, "trajectory.csv"), "rb") as b:
        assert a.read() == b.read()


def test_replay_check_accepts_the_run_and_refuses_a_damaged_file(paper_potential_run, tmp_path):
    _, out = paper_potential_run
    ok = zswarm("replay", out, "--check")
    assert ok.returncode == 0, ok.stderr
    assert "/map/robots/1" in ok.stdout and "sim_time 0.00 s" in ok.stdout
    damaged = tmp_path / "damaged"
    shutil.copytree(out, damaged)
    rrd = damaged / "replay.rrd"
    rrd.write_bytes(rrd.read_bytes()[: rrd.stat().st_size // 3])
    bad = zswarm("replay", str(damaged), "--check")
    assert bad.returncode == 1
    assert "zswarm: error:" in bad.stderr and "Traceback" not in bad.stderr


def png_size(path):
    with open(path, "rb") as fh:
        head = fh.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


def test_report_writes_the_figures(paper_leader_follower_run):
    _, out = paper_leader_follower_run
    for name in ("trajectories.png", "orientation_error.png", "formation_error.png"):
        path = os.path.join(out, "figures", name)
        assert os.path.getsize(path) > 10_000, name
        assert png_size(path) == (960, 720), name
    assert not os.path.exists(os.path.join(out, "figures", "lyapunov.png"))
    assert png_size(os.path.join(out, "figures", "lphi_error.png")) == (960, 720)
    svg = open(os.path.join(out, "figures", "trajectories.svg"), encoding="utf-8").read()
    for label in ("t = 0 s", "t = 10 s", "t = 20 s", "start", "end"):     # round, labelled
        assert f">{label}<" in svg, label
    orient = open(os.path.join(out, "figures", "orientation_error.svg"), encoding="utf-8").read()
    assert ">time (s)<" in orient
    motion = load_summary(out)["motion"]            # the speed figure names the reversals
    speed = open(os.path.join(out, "figures", "speed.svg"), encoding="utf-8").read()
    total = sum(motion["reversals"].values())
    assert total >= 2 and f"({total} episodes in all)" in speed
    assert f"{motion['reversals']['2']} reversals" in speed
    again = zswarm("report", out)
    assert again.returncode == 0 and "trajectories.png" in again.stdout
    assert "Lyapunov W: not drawn (eq. (12) is law (11)'s Lyapunov function, not the combined" \
        in again.stdout
    missing = zswarm("report", os.path.join(out, "nope"))
    assert missing.returncode == 2 and "not a run directory" in missing.stderr


def test_the_potential_law_gets_its_lyapunov_figure_and_series(paper_potential_run):
    _, out = paper_potential_run
    path = os.path.join(out, "figures", "lyapunov.png")
    assert os.path.getsize(path) > 10_000 and png_size(path) == (960, 720)
    rows, _, _ = read_rrd(os.path.join(out, "replay.rrd"))
    assert rows["/series/lyapunov"] == load_summary(out)["ticks"]


def test_snapshot_times_are_round():
    from zswarm.views.figures import snapshot_times
    assert snapshot_times(37.95) == [0, 10, 20, 30, 37.95]
    assert snapshot_times(12.0) == [0, 2, 4, 6, 8, 10, 12]
    assert snapshot_times(600.0) == [0, 120, 240, 360, 480, 600]


def test_the_collision_is_marked_where_it_happened(paper_lphi_only_run):
    _, out = paper_lphi_only_run
    assert load_summary(out)["collisions"]
    svg = open(os.path.join(out, "figures", "trajectories.svg"), encoding="utf-8").read()
    assert ">collision<" in svg
