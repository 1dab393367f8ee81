"""Installed, the project is one import name, zswarm: nothing named agents, world,
protocol or scripts is imported, and a run works from any directory."""
import json
import os
import subprocess
import sys

from conftest import SCENARIOS

PARTS = ("agents", "world", "protocol", "scripts")


def test_every_module_imports_under_zswarm_only(tmp_path):
    code = ("import pkgutil, importlib, sys\n"
            "names = []\n"
            "for pkg in ('zswarm', 'zswarm.agents', 'zswarm.world', 'zswarm.protocol'):\n"
            "    mod = importlib.import_module(pkg)\n"
            "    names += [m.name for m in pkgutil.iter_modules(mod.__path__, pkg + '.') if not m.ispkg]\n"
            "for n in names: importlib.import_module(n)\n"
            "print(len(names), sorted({m.split('.')[0] for m in sys.modules} & set(%r)))" % (PARTS,))
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    count, stray = proc.stdout.split(" ", 1)
    assert int(count) > 40 and stray.strip() == "[]"
    for part in PARTS:
        gone = subprocess.run([sys.executable, "-c", f"import {part}"], cwd=tmp_path,
                              capture_output=True, text=True, timeout=60)
        assert gone.returncode != 0 and "No module named" in gone.stderr


def test_a_run_from_another_directory(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "zswarm.cli", "run",
                           os.path.join(SCENARIOS, "paper_potential.toml"), "--out", str(out),
                           "--set", "max_time_s=1", "--no-replay"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ticks"] == 20 and summary["status"] == "timeout"
