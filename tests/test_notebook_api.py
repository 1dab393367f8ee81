"""The notebook API: a simulation stepped in pieces gives the in-process run's bytes; a
sweep over a grid and a margin search from Python run real swarms and return their
tables; the example notebook runs as it stands."""
import os

import pandas as pd
import pytest
from conftest import ROOT, SCENARIOS

import zswarm

PAPER = os.path.join(SCENARIOS, "paper_potential.toml")
# the paper's formation on half its route (arrives at 21.5 s; the delay margin lies between
# 750 and 1125 ms, as tests/test_margin.py finds through the command line)
SHORT = ["max_time_s=30", "target.position_m=[12.0, 10.0]"]


def test_a_simulation_stepped_in_pieces_writes_the_in_process_runs_bytes(tmp_path):
    sc = zswarm.load_scenario(PAPER, SHORT)
    whole = zswarm.run(sc, tmp_path / "whole", in_process=True)
    sim = zswarm.Simulation(sc, tmp_path / "stepped")
    assert (sim.tick, sim.done, sim.summary()["status"]) == (0, False, "running")
    assert sim.step() == 1 and sim.tick == 1
    assert sim.step(37) == 37 and sim.tick == 38 and sim.t_s == pytest.approx(38 * 0.05)
    poses = sim.poses()                     # the states of tick 38, as the run's row of it
    assert list(poses.robot_id) == [1, 2, 3] and poses.live.all()
    row = whole.trajectory().query("tick == 38")
    for col in ("x_m", "y_m", "theta_rad", "v_mps", "omega_radps"):
        assert poses[col].tolist() == row[col].tolist(), col
    assert not os.path.exists(os.path.join(sim.path, "summary.json"))   # not ended: no summary
    stepped = sim.step(None)
    assert sim.done and sim.tick == 38 + stepped == whole.summary["ticks"]
    assert sim.step(5) == 0                                            # ended: nothing more
    for name in ("trajectory.csv", "diagnostics.csv", "scenario.toml"):
        with open(os.path.join(whole.path, name), "rb") as a, open(os.path.join(sim.path, name), "rb") as b:
            assert a.read() == b.read(), name
    ended = sim.summary()
    for key in ("status", "arrival_time_s", "ticks", "collisions", "formation_error_final_m",
                "final_states", "links", "events"):
        assert ended[key] == whole.summary[key], key
    assert ended["status"] == "arrived"
    assert sim.poses().x_m.tolist() == [ended["final_states"][str(r)]["x_m"] for r in (1, 2, 3)]
    run = sim.run()                                                   # the Run of its directory
    assert run.path == sim.path and run.status == "arrived"


def test_a_simulation_refuses_what_it_cannot_take(tmp_path):
    with pytest.raises(zswarm.ScenarioError, match="max_time_s"):
        zswarm.Simulation(PAPER, tmp_path / "a", overrides=["max_time_s=-1"])
    sim = zswarm.Simulation(PAPER, tmp_path / "b")
    with pytest.raises(ValueError, match="n: expected a count"):
        sim.step(-1)
    with pytest.raises(zswarm.RunError, match="not empty"):
        zswarm.Simulation(PAPER, tmp_path / "b")


def test_sweep_over_a_grid_returns_one_row_per_run(tmp_path):
    sc = zswarm.load_scenario(PAPER, SHORT)
    out = tmp_path / "sweep"
    frame = zswarm.sweep(sc, grid={"network.loss": [0.0, 0.3]}, seeds=2, jobs=2, out=out)
    assert len(frame) == 4
    cells = sorted(zip(frame["network.loss"], frame.seed, strict=True))
    assert cells == [(0.0, 1), (0.0, 2), (0.3, 1), (0.3, 2)]
    assert (frame.status == "arrived").all()
    assert (frame[frame["network.loss"] == 0.0].drop_ratio == 0).all()
    assert frame[frame["network.loss"] == 0.3].drop_ratio.between(0.2, 0.4).all()
    assert sorted(os.listdir(out / "runs")) == [
        "loss=0.0-seed1", "loss=0.0-seed2", "loss=0.3-seed1", "loss=0.3-seed2"]
    agg = pd.read_csv(out / "aggregate.csv")
    assert list(agg.runs) == [2, 2]
    again = zswarm.sweep(sc, grid={"network.loss": [0.0, 0.3]}, seeds=2, out=out)  # resumed
    assert again.drop(columns="wall_time_s").equals(frame.drop(columns="wall_time_s"))
    with pytest.raises(zswarm.ScenarioError, match="network.losss"):
        zswarm.sweep(sc, grid={"network.losss": [0.1]}, out=tmp_path / "bad")


def test_margin_from_python_finds_the_delay_margin(tmp_path):
    sc = zswarm.load_scenario(PAPER, SHORT)
    m = zswarm.margin(sc, vary="network.delay_ms", range=(0, 3000), seeds=1, scan=3,
                      resolution=500, out=tmp_path / "m")
    assert m.key == "network.delay_ms"
    assert m.criterion == ("arrived", "no-collision", "formation-error<=0.1")
    (margin,), (first,) = m.margins, m.first_failures
    assert 750 <= margin < first <= 1500 and first - margin <= 500
    assert m.mean == margin and not m.alternates
    probes = m.probes()
    assert set(probes.value) >= {0, 1500, 3000}
    assert probes.set_index("value").passed.loc[margin] == 1
    assert probes.set_index("value").passed.loc[first] == 0


def test_the_example_notebook_runs_as_it_stands(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(os.path.join(ROOT, "examples", "notebook.ipynb"), as_version=4)
    os.symlink(SCENARIOS, tmp_path / "scenarios")
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.get("outputs", []))
    errors = [o for c in nb.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors
    assert "status: arrived" in text
    assert any("image/png" in o.get("data", {}) for c in nb.cells for o in c.get("outputs", []))
