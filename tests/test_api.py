"""The Python API: the README's notebook cell as it stands, an in-process run that gives
the distributed run's bytes, and errors that name what was wrong."""
import os
import re
import subprocess
import sys

import pandas as pd
import pytest
from conftest import ROOT, SCENARIOS, load_summary

import zswarm


def readme_cell() -> str:
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as fh:
        text = fh.read()
    section = text[text.index("## From Python"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_notebook_cell_runs_as_it_stands(tmp_path):
    os.symlink(SCENARIOS, tmp_path / "scenarios")
    proc = subprocess.run([sys.executable, "-c", readme_cell()], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stderr == ""                   # quiet: the API's runs print nothing
    first = proc.stdout.splitlines()[0].split()
    assert first[0] == "arrived" and 30 < float(first[1]) < 40 and float(first[2]) < 0.05
    assert "events: ['arrival', 'start']" in proc.stdout
    run = zswarm.open_run(tmp_path / "runs" / "notebook")
    assert run.summary["ticks"] == len(run.trajectory()) // 3


def test_in_process_run_writes_the_distributed_runs_bytes(paper_potential_run, tmp_path):
    _, out = paper_potential_run
    quick = zswarm.run(os.path.join(SCENARIOS, "paper_potential.toml"), tmp_path / "q",
                       in_process=True)
    for name in ("trajectory.csv", "diagnostics.csv"):
        with open(os.path.join(out, name), "rb") as a, open(os.path.join(quick.path, name), "rb") as b:
            assert a.read() == b.read(), name
    full = load_summary(out)
    for key in ("arrived", "arrival_time_s", "ticks", "collisions", "formation_error_final_m",
                "orientation_error_final_rad", "min_pair_distance_m", "final_states", "links"):
        assert quick.summary[key] == full[key], key
    assert quick.summary["in_process"] is True
    assert [e["text"] for e in quick.events] == [e["text"] for e in full["events"] if e["kind"] != "start"]


def test_parquet_holds_the_csv_rows_exactly(paper_potential_run):
    _, out = paper_potential_run
    run = zswarm.open_run(out)
    frame = run.trajectory()
    assert str(frame.tick.dtype) == "int64" and str(frame.x_m.dtype) == "float64"
    assert frame.equals(pd.read_csv(os.path.join(out, "trajectory.csv")))
    links = run.links()
    assert sorted(zip(links.src, links.dst, strict=False)) == [(1, 2), (1, 3), (2, 1), (2, 3), (3, 1), (3, 2)]
    assert (links.dropped == 0).all() and (links.sent == links.delivered).all()


def test_errors_name_what_was_wrong(tmp_path):
    with pytest.raises(zswarm.ScenarioError, match="unknown key 'gains.k9'"):
        zswarm.load_scenario(os.path.join(SCENARIOS, "paper_potential.toml"), ["gains.k9=1"])
    with pytest.raises(zswarm.RunError, match="no summary.json"):
        zswarm.open_run(tmp_path)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("keep me")
    with pytest.raises(zswarm.RunError, match="not empty"):
        zswarm.run(os.path.join(SCENARIOS, "paper_potential.toml"), tmp_path / "full", in_process=True)
    assert (tmp_path / "full" / "x").read_text() == "keep me"


def test_the_library_changes_nothing_in_the_callers_process(tmp_path):
    """Importing zswarm, loading a scenario, running it (in process and as real processes)
    and drawing its figures leave the caller's SIGINT and SIGTERM handlers, its matplotlib
    backend and its rcParams as they were (a notebook's Ctrl-C and inline plots keep
    working)."""
    code = f"""
import signal, sys
import matplotlib
matplotlib.use("svg")                      # the user's own choice, before zswarm
import matplotlib.pyplot as plt
before = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM),
          matplotlib.get_backend(), dict(matplotlib.rcParams), len(plt.get_fignums()))
import zswarm
sc = zswarm.load_scenario({os.path.join(SCENARIOS, "paper_potential.toml")!r}, ["max_time_s=1"])
mid = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
zswarm.run(sc, {str(tmp_path / "a")!r}, in_process=True)
real = zswarm.run(sc, {str(tmp_path / "b")!r}, replay=False)
from zswarm.views.figures import write_figures
write_figures(real.path, ("png", "svg"))
after = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM),
         matplotlib.get_backend(), dict(matplotlib.rcParams), len(plt.get_fignums()))
assert mid == before[:2], (mid, before[:2])
for name, b, a in zip(("SIGINT", "SIGTERM", "backend", "rcParams", "figures"), before, after):
    assert a == b, (name, b, a)
print("unchanged", real.summary["ticks"])
"""
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.split() == ["unchanged", "20"]
    assert (tmp_path / "b" / "figures" / "trajectories.png").exists()
