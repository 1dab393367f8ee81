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


def test_the_wheel_puts_zswarm_alone_into_site_packages(tmp_path):
    """What `pip install .` would install: the wheel's top-level names, and the
    distribution's top_level.txt of this installation."""
    import glob
    import zipfile
    from importlib import metadata
    import shutil
    root = os.path.dirname(SCENARIOS)
    src = tmp_path / "src"                  # a copy: the build leaves nothing in the clone
    src.mkdir()
    for part in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(os.path.join(root, part), src / part)
    for part in PARTS:
        shutil.copytree(os.path.join(root, part), src / part,
                        ignore=shutil.ignore_patterns("__pycache__"))
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
                           "--wheel-dir", str(tmp_path), str(src)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (wheel,) = glob.glob(str(tmp_path / "zswarm-*.whl"))
    names = {n.split("/")[0] for n in zipfile.ZipFile(wheel).namelist()}
    assert {n for n in names if not n.endswith(".dist-info")} == {"zswarm"}
    inside = {n for n in zipfile.ZipFile(wheel).namelist()}
    assert {"zswarm/agents/process.py", "zswarm/world/process.py", "zswarm/protocol/config.py",
            "zswarm/cli.py", "zswarm/api.py"} <= inside
    top = metadata.distribution("zswarm").read_text("top_level.txt").split()
    assert top == ["zswarm"]
