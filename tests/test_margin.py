"""`zswarm margin`: a delay margin of the paper's potential law found by scan and bisection
through real runs, resumed without running again; bad input refused in one line."""
import json
import os
import shutil
import signal
import subprocess
import sys
import time

from conftest import ROOT, SCENARIOS, load_summary, zswarm

from zswarm.experiments import margin

PAPER = os.path.join(SCENARIOS, "paper_potential.toml")
# the paper's formation on half its route: it arrives at 21.5 s, the runs that fail stop at
# 30 s (the delay margin lies between 750 and 1125 ms)
SHORT = ["--set", "max_time_s=30", "--set", "target.position_m=[12.0, 10.0]"]


def test_delay_margin_by_scan_and_bisection_then_resumed_and_interrupted(tmp_path):
    out = str(tmp_path / "m")
    args = ["margin", PAPER, "--vary", "network.delay_ms", "--range", "0:3000", "--scan", "3",
            "--resolution", "500", *SHORT, "--out", out]
    first = zswarm(*args)
    assert first.returncode == 0, first.stderr[-2000:]
    doc = json.load(open(os.path.join(out, "margin.json")))
    assert doc["key"] == "network.delay_ms"
    assert doc["criterion"] == ["arrived", "no-collision", "formation-error<=0.1"]
    (seed,) = doc["seeds"]
    by_value = {p["value"]: p for p in seed["probes"]}
    assert {0.0, 1500.0, 3000.0} <= set(by_value)                 # the coarse scan
    assert by_value[seed["margin"]]["passed"] and not by_value[seed["first_failure"]]["passed"]
    assert 0 < seed["first_failure"] - seed["margin"] <= 500        # the stated resolution
    assert all(p["passed"] for v, p in by_value.items() if v <= seed["margin"])
    assert by_value[0.0]["metrics"]["formation-error"] < 0.01
    assert os.path.getsize(os.path.join(out, "margin.png")) > 5000
    rows = open(os.path.join(out, "margin.csv")).read().splitlines()
    assert rows[0] == "seed,value,passed,status,arrived,no-collision,formation-error"
    assert len(rows) == 1 + len(seed["probes"])
    runs = sorted(os.listdir(os.path.join(out, "runs")))
    stamps = {r: os.path.getmtime(os.path.join(out, "runs", r, "summary.json")) for r in runs}
    again = zswarm(*args)
    assert again.returncode == 0
    assert json.load(open(os.path.join(out, "margin.json")))["seeds"][0]["margin"] == seed["margin"]
    assert stamps == {r: os.path.getmtime(os.path.join(out, "runs", r, "summary.json")) for r in runs}

    # a run at 0.9 x the margin passes the criterion (the first failure's probe failed it)
    below = str(tmp_path / "below")
    assert zswarm("run", PAPER, "--out", below, "--no-figures", "--quiet", *SHORT,
                  "--set", f"network.delay_ms={0.9 * seed['margin']}").returncode == 0
    assert margin.passes(load_summary(below), margin.parse_criterion(margin.DEFAULT_CRITERION))[0]

    # Ctrl-C part-way (the whole process group, as a terminal sends it), then the same
    # command: the same margin.json as the search that was never interrupted. To keep the
    # test short the interrupted search starts from the finished coarse scan (as a resumed
    # one would) and is interrupted in its first bisection probe.
    cut = str(tmp_path / "cut")
    cut_args = [a if a != out else cut for a in args]
    scan = [r for r in runs if float(r.rsplit("=", 1)[1]) in (0.0, 1500.0, 3000.0)]
    for r in scan:
        shutil.copytree(os.path.join(out, "runs", r), os.path.join(cut, "runs", r))
    search = subprocess.Popen([sys.executable, "-m", "zswarm.cli", *cut_args], cwd=ROOT,
                              start_new_session=True, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not any(
            os.path.exists(os.path.join(cut, "runs", r, "trajectory.csv"))
            for r in os.listdir(os.path.join(cut, "runs")) if r not in scan):
        time.sleep(0.05)
    os.killpg(search.pid, signal.SIGINT)                 # a bisection probe is running
    search.communicate(timeout=120)
    assert search.returncode == 130 and not os.path.exists(os.path.join(cut, "margin.json"))
    resumed = zswarm(*cut_args)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    with open(os.path.join(cut, "margin.json")) as a, open(os.path.join(out, "margin.json")) as b:
        assert json.load(a) == json.load(b)


def test_bad_criterion_and_range_are_refused_in_one_line(tmp_path):
    bad = zswarm("margin", PAPER, "--vary", "network.loss", "--range", "0:1", "--require",
                 "arrived,fast", "--out", str(tmp_path / "x"))
    assert bad.returncode == 2 and "unknown check 'fast'" in bad.stderr
    assert "Traceback" not in bad.stderr and not (tmp_path / "x").exists()
    rng = zswarm("margin", PAPER, "--vary", "network.loss", "--range", "0.5:0.1",
                 "--out", str(tmp_path / "y"))
    assert rng.returncode == 2 and "expected LO < HI" in rng.stderr
    key = zswarm("margin", PAPER, "--vary", "network.loss", "--range", "0:1.5", "--out", str(tmp_path / "z"))
    assert key.returncode == 2 and "network.loss: expected a value in [0, 1]" in key.stderr


def test_two_keys_give_the_boundary_curve(tmp_path):
    out = str(tmp_path / "b")
    proc = zswarm("margin", PAPER, "--vary", "network.delay_ms", "--range", "0:2500",
                  "--vary", "network.loss", "--range", "0:0.5", "--scan", "2", "--scan2", "2",
                  "--resolution", "1250", *SHORT, "--out", out)
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.load(open(os.path.join(out, "margin.json")))
    assert doc["key"] == "network.delay_ms" and doc["key2"] == "network.loss"
    assert [b["value"] for b in doc["boundary"]] == [0.0, 0.5]
    for b in doc["boundary"]:
        (seed,) = b["seeds"]
        by_value = {p["value"]: p for p in seed["probes"]}
        assert by_value[0.0]["passed"] and not by_value[2500.0]["passed"]
        assert seed["margin"] in (0.0, 1250.0) and b["mean"] == seed["margin"]
    header = open(os.path.join(out, "margin.csv")).readline().strip()
    assert header.startswith("network.loss,seed,value,passed,status")
    assert os.path.getsize(os.path.join(out, "margin.png")) > 5000
    assert "network.loss = 0.5: seed 1: margin" in proc.stdout
