"""`zswarm compare`: a run against itself and against a lossy run of the same scenario,
through the CLI; the .rrd holds both runs under roots of their own."""
import json
import os
from collections import Counter

import pytest
import rerun as rr
from conftest import SCENARIOS, load_summary, zswarm


def test_compare_a_clean_and_a_lossy_run(paper_potential_run, tmp_path):
    _, clean = paper_potential_run
    lossy = str(tmp_path / "lossy")
    assert zswarm("run", os.path.join(SCENARIOS, "paper_potential.toml"), "--out", lossy,
                  "--set", "network.loss=0.2", "--no-figures", "--no-replay").returncode == 0
    out = str(tmp_path / "cmp")
    proc = zswarm("compare", clean, lossy, "--out", out)
    assert proc.returncode == 0, proc.stderr
    doc = json.load(open(os.path.join(out, "compare.json")))
    first = doc["first_divergent_tick"]
    assert first is not None and 0 < first < 20                 # the first lost pose's effect
    with open(os.path.join(clean, "trajectory.csv")) as a, open(os.path.join(lossy, "trajectory.csv")) as b:
        ra, rb = a.read().splitlines()[1:], b.read().splitlines()[1:]
    diverged = [int(x.split(",")[0]) for x, y in zip(ra, rb, strict=False) if x != y]
    assert diverged[0] == first
    drop = doc["metrics"]["drop_ratio"]
    assert drop["values"]["paper_potential"] == 0.0
    assert drop["difference"]["lossy"] == load_summary(lossy)["drop_ratio"] > 0.1
    assert f"first divergent tick: {first}" in proc.stdout
    motion = load_summary(lossy)["motion"]
    assert doc["metrics"]["reversals"]["values"]["lossy"] == sum(motion["reversals"].values())
    assert doc["metrics"]["max_jerk_mps3"]["values"]["lossy"] == max(motion["max_jerk_mps3"].values())
    assert doc["metrics"]["path_length_max_m"]["difference"]["lossy"] == pytest.approx(
        max(motion["path_length_m"].values())
        - max(load_summary(clean)["motion"]["path_length_m"].values()))
    rows = Counter()
    for chunk in rr.chunk.RrdReader(os.path.join(out, "compare.rrd")).stream():
        rows[chunk.entity_path] += chunk.num_rows
    ticks = load_summary(clean)["ticks"]
    for name in ("paper_potential", "lossy"):
        assert rows[f"/runs/{name}/map/robots/1"] == ticks
        assert rows[f"/runs/{name}/series/spread"] == ticks


def test_a_run_compared_with_itself_is_identical(paper_potential_run, tmp_path):
    _, clean = paper_potential_run
    proc = zswarm("compare", clean, clean, "--out", str(tmp_path / "same"))
    assert proc.returncode == 0
    doc = json.load(open(tmp_path / "same" / "compare.json"))
    assert doc["first_divergent_tick"] is None and "identical" in proc.stdout
    assert [r["name"] for r in doc["runs"]] == ["paper_potential", "paper_potential-2"]
    bad = zswarm("compare", clean, str(tmp_path), "--out", str(tmp_path / "x"))
    assert bad.returncode == 2 and "not a run directory" in bad.stderr
