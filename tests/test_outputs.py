"""A run's outputs are found by name (zswarm.views.outputs): `zswarm export --format NAME`
writes the module of that name, a wrong name is one line naming ours, and a new output is
one file in that package (added here to a copy of the package, as a user would)."""
import os
import shutil
import subprocess
import sys

from tests.conftest import ROOT, SCENARIOS
from zswarm.views import outputs

CLI = [sys.executable, "-m", "zswarm.cli"]

POSITIONS = '''"""positions.txt: each robot's last position, one line per robot."""
import csv
import os

FILE = "positions.txt"
DESCRIPTION = "each robot's last position"


def write(run_dir, path=None):
    from zswarm.views.outputs import OutputError
    src = os.path.join(run_dir, "trajectory.csv")
    if not os.path.exists(src):
        raise OutputError(f"{run_dir}: no trajectory.csv")
    last = {}
    with open(src, newline="") as fh:
        for row in csv.DictReader(fh):
            last[row["robot_id"]] = (row["x_m"], row["y_m"])
    path = path or os.path.join(run_dir, FILE)
    with open(path, "w") as fh:
        fh.writelines(f"{rid} {x} {y}\\n" for rid, (x, y) in sorted(last.items()))
    return path
'''


def small_run(tmp_path):
    import zswarm
    sc = zswarm.load_scenario(os.path.join(SCENARIOS, "paper_potential.toml"), ["max_time_s=1"])
    return zswarm.run(sc, out=str(tmp_path / "run"), in_process=True).path


def test_export_writes_the_output_named_and_refuses_another_in_one_line(tmp_path):
    run = small_run(tmp_path)
    assert "mcap" in outputs.names()
    done = subprocess.run([*CLI, "export", run, "--format", "mcap"], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0 and os.path.getsize(os.path.join(run, "run.mcap")) > 1000, done.stderr
    bad = subprocess.run([*CLI, "export", run, "--format", "nope"], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2 and bad.stderr.strip().splitlines()[-1] == \
        "zswarm: error: --format: no output 'nope' (ours: mcap)"
    assert "Traceback" not in bad.stderr


def test_a_new_output_is_one_file_in_the_outputs_package(tmp_path):
    """zswarm laid out as installed, its own modules copied: one file added to
    views/outputs and `zswarm export --format positions` writes it, `--help` names it."""
    pkg = tmp_path / "tree" / "zswarm"
    shutil.copytree(os.path.join(ROOT, "scripts"), pkg, ignore=shutil.ignore_patterns("__pycache__"))
    for part in ("agents", "world", "protocol", "scenarios"):
        os.symlink(os.path.join(ROOT, part), pkg / part)
    (pkg / "views" / "outputs" / "positions.py").write_text(POSITIONS)
    run = small_run(tmp_path)
    env = dict(os.environ, PYTHONPATH=str(tmp_path / "tree"))
    done = subprocess.run([*CLI, "export", run, "--format", "positions"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = (tmp_path / "run" / "positions.txt").read_text().splitlines()
    assert [ln.split()[0] for ln in lines] == ["1", "2", "3"]
    helped = subprocess.run([*CLI, "export", "--help"], cwd=tmp_path, env=env, capture_output=True,
                            text=True, timeout=120)
    assert "mcap, positions" in helped.stdout
