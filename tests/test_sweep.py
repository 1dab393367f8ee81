"""A small sweep end to end through the CLI, then again to show it resumes."""
import csv
import os

import pytest

from tests.conftest import SCENARIOS, zswarm


def write_sweep(tmp_path, grid_loss="[0.0, 0.3]"):
    path = tmp_path / "small.toml"
    base = os.path.join(SCENARIOS, "paper_leader_follower.toml")
    path.write_text(f'base = "{base}"\nseeds = [1, 2]\nparallel = 2\nset = ["max_time_s=4"]\n'
                    f'[grid]\n"network.loss" = {grid_loss}\n"network.delay_ms" = [0, 100]\n')
    return str(path)


def test_small_sweep_runs_then_resumes(tmp_path):
    sweep, out = write_sweep(tmp_path), str(tmp_path / "sweep")
    first = zswarm("sweep", sweep, "--out", out)
    assert first.returncode == 0, first.stderr
    assert "8 to run" in first.stderr
    with open(os.path.join(out, "results.csv")) as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 8
    assert {(r["network.loss"], r["network.delay_ms"], r["seed"]) for r in rows} == {
        (loss, d, s) for loss in ("0.0", "0.3") for d in ("0", "100") for s in ("1", "2")}
    assert all(r["status"] == "timeout" for r in rows)      # 4 s is too short to arrive
    lossy = [float(r["drop_ratio"]) for r in rows if r["network.loss"] == "0.3"]
    assert all(0.1 < x < 0.5 for x in lossy)
    assert all(float(r["drop_ratio"]) == 0.0 for r in rows if r["network.loss"] == "0.0")
    with open(os.path.join(out, "aggregate.csv")) as fh:
        agg = list(csv.DictReader(fh))
    assert len(agg) == 4 and all(a["runs"] == "2" for a in agg)
    for a in agg:              # no run arrived: a share of 0 with a Wilson interval in [0, 1]
        assert float(a["arrived_mean"]) == 0.0 and float(a["arrived_lo"]) == 0.0
        assert 0.5 < float(a["arrived_hi"]) < 1.0
        assert float(a["formation_error_final_m_lo"]) >= 0.0      # cannot be negative
        assert float(a["formation_error_final_m_lo"]) <= float(a["formation_error_final_m_mean"])
        # two runs: their median is their mean; too few to resample, so no bootstrap interval
        assert float(a["formation_error_final_m_median"]) == pytest.approx(
            float(a["formation_error_final_m_mean"]))
        assert a["formation_error_final_m_median_lo"] == a["formation_error_final_m_p90_hi"] == ""
    assert os.path.getsize(os.path.join(out, "plots", "formation_error_final_m.png")) > 5000
    mtimes = {d: os.path.getmtime(os.path.join(out, "runs", d, "summary.json"))
              for d in os.listdir(os.path.join(out, "runs"))}
    again = zswarm("sweep", sweep, "--out", out)
    assert again.returncode == 0, again.stderr
    assert "8 already done, 0 to run" in again.stderr
    assert mtimes == {d: os.path.getmtime(os.path.join(out, "runs", d, "summary.json"))
                      for d in os.listdir(os.path.join(out, "runs"))}


def test_sweep_with_a_bad_cell_is_refused_before_running(tmp_path):
    sweep = write_sweep(tmp_path, grid_loss="[0.0, 1.5]")
    proc = zswarm("sweep", sweep, "--out", str(tmp_path / "bad"))
    assert proc.returncode == 2
    assert "network.loss: expected a value in [0, 1]" in proc.stderr
    assert not (tmp_path / "bad").exists()


def test_a_run_that_fails_inside_a_sweep_is_recorded_and_the_rest_go_on(tmp_path):
    """A real failure (the user law raises in every robot: every robot is lost) in one cell."""
    path = tmp_path / "explodes.toml"
    base = os.path.join(SCENARIOS, "paper_potential.toml")
    path.write_text(f'base = "{base}"\nseeds = [1]\nparallel = 2\n'
                    'set = ["max_time_s=1", \'formation.law="tests.laws.explodes:law"\']\n'
                    '[grid]\n"params.explode" = [false, true]\n')
    out = str(tmp_path / "sweep")
    proc = zswarm("sweep", str(path), "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert "failed: every robot was lost" in proc.stderr
    with open(os.path.join(out, "results.csv")) as fh:
        rows = {r["params.explode"]: r for r in csv.DictReader(fh)}
    assert rows["True"]["status"] == "failed" and rows["True"]["reason"] == "every robot was lost"
    assert rows["False"]["status"] == "timeout" and rows["False"]["reason"] == ""
    with open(os.path.join(out, "aggregate.csv")) as fh:
        agg = {a["params.explode"]: a for a in csv.DictReader(fh)}
    assert agg["True"]["runs"] == "1" and agg["True"]["failed"] == "1"
    assert agg["False"]["failed"] == "0"
    done = os.path.join(out, "runs", next(d for d in os.listdir(os.path.join(out, "runs"))
                                          if "False" in d or "false" in d), "summary.json")
    mtime = os.path.getmtime(done)
    again = zswarm("sweep", str(path), "--out", out)          # resume: the failed one again
    assert again.returncode == 0, again.stderr
    assert "1 already done, 1 to run (1 failed or unfinished before: run again)" in again.stderr
    assert os.path.getmtime(done) == mtime


def test_a_sweep_over_n_on_the_radio_shows_the_channel_losing_more_with_more_robots(tmp_path):
    """``base`` as a grid key varies N: each cell carries its robot count, and on the radio
    at 1 Mbit/s the 10-robot swarm's frames are delivered less often than the paper's
    3 robots' (the shared channel), with the pose age in every row."""
    path = tmp_path / "n.toml"
    path.write_text(f'seeds = [1]\nparallel = 2\nset = [\'network.model="radio"\', "max_time_s=2"]\n'
                    f'[grid]\nbase = ["{os.path.join(SCENARIOS, "paper_potential.toml")}", '
                    f'"{os.path.join(SCENARIOS, "swarm_10.toml")}"]\n"network.radio.rate_mbps" = [1.0]\n')
    out = str(tmp_path / "sweep")
    proc = zswarm("sweep", str(path), "--out", out)
    assert proc.returncode == 0, proc.stderr
    with open(os.path.join(out, "results.csv")) as fh:
        rows = {r["base"]: r for r in csv.DictReader(fh)}
    assert set(rows) == {"paper_potential", "swarm_10"}
    few, many = rows["paper_potential"], rows["swarm_10"]
    assert int(few["robots"]) < int(many["robots"]) == 10
    assert 0.0 < float(many["delivered_share"]) < float(few["delivered_share"]) <= 1.0
    assert all(float(r["pose_age_ms_p50"]) >= 50.0 for r in rows.values())   # at least a tick
    assert os.path.getsize(os.path.join(out, "plots", "delivered_share.png")) > 5000
