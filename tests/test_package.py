"""Installed, the project is one import name, zswarm: nothing named agents, world,
protocol or scripts is imported, and a run works from any directory."""
import json
import os
import subprocess
import sys

import pytest
from conftest import ROOT, SCENARIOS

PARTS = ("agents", "world", "protocol", "scripts")


def test_every_module_imports_under_zswarm_only(tmp_path):
    code = ("import pkgutil, importlib, sys\n"
            "names = []\n"
            "for pkg in ('zswarm', 'zswarm.agents', 'zswarm.world', 'zswarm.protocol'):\n"
            "    mod = importlib.import_module(pkg)\n"
            "    names += [m.name for m in pkgutil.iter_modules(mod.__path__, pkg + '.') if not m.ispkg]\n"
            "for n in names: importlib.import_module(n)\n"
            f"print(len(names), sorted({{m.split('.')[0] for m in sys.modules}} & set({PARTS!r})))")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    count, stray = proc.stdout.split(" ", 1)
    assert int(count) > 40 and stray.strip() == "[]"
    for part in PARTS:
        # a module of that name may come from another distribution (zenoh-ros2-sdk, a test
        # dependency, installs a top-level `scripts`): never from this repository
        gone = subprocess.run([sys.executable, "-c", f"import {part} as m; print(*getattr(m, '__path__', "
                               f"[getattr(m, '__file__', '')]), sep='\\n')"], cwd=tmp_path,
                              capture_output=True, text=True, timeout=60)
        if gone.returncode == 0:
            ours = os.path.join(ROOT, part)
            assert all(p != ours and not p.startswith(ours + os.sep) for p in gone.stdout.split()), \
                (part, gone.stdout)
        else:
            assert "No module named" in gone.stderr


def test_a_run_from_another_directory(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "zswarm.cli", "run",
                           os.path.join(SCENARIOS, "paper_potential.toml"), "--out", str(out),
                           "--set", "max_time_s=1", "--no-replay"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ticks"] == 20 and summary["status"] == "timeout"


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """The wheel `pip install .` would install, built from a copy (the build leaves nothing
    in the clone)."""
    import glob
    import shutil
    tmp = tmp_path_factory.mktemp("wheel")
    root = os.path.dirname(SCENARIOS)
    src = tmp / "src"
    src.mkdir()
    for part in ("pyproject.toml", "setup.py", "README.md", "LICENSE"):
        shutil.copy(os.path.join(root, part), src / part)
    for part in PARTS + ("scenarios",):
        shutil.copytree(os.path.join(root, part), src / part,
                        ignore=shutil.ignore_patterns("__pycache__", "*.png", "*.so"))
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
                           "--wheel-dir", str(tmp), str(src)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (found,) = glob.glob(str(tmp / "zswarm-*.whl"))
    return found


def test_the_wheel_puts_zswarm_alone_into_site_packages(wheel):
    """What `pip install .` would install: the wheel's top-level names, and the
    distribution's top_level.txt of this installation."""
    import zipfile
    from importlib import metadata
    names = {n.split("/")[0] for n in zipfile.ZipFile(wheel).namelist()}
    assert {n for n in names if not n.endswith(".dist-info")} == {"zswarm"}
    inside = {n for n in zipfile.ZipFile(wheel).namelist()}
    assert {"zswarm/agents/process.py", "zswarm/world/process.py", "zswarm/protocol/config.py",
            "zswarm/cli.py", "zswarm/api.py"} <= inside
    if not os.environ.get("ZSWARM_PURE"):          # the per-tick maths, compiled by mypyc
        from zswarm.protocol.compiled import GROUPS
        for folder, names in GROUPS.values():
            for name in names:
                assert any(n.startswith(f"zswarm/{folder}/{name}.cpython-") for n in inside), name
    top = metadata.distribution("zswarm").read_text("top_level.txt").split()
    assert top == ["zswarm"]


def test_the_wheel_alone_carries_the_scenarios_and_runs_them(wheel, tmp_path):
    """Installed from a wheel, without the repository: the scenarios ship as package data
    (zswarm.scenarios), zswarm bench finds them there, and the paper run works."""
    site = tmp_path / "site"
    inst = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--quiet",
                           "--target", str(site), str(wheel)], capture_output=True, text=True,
                          timeout=300)
    assert inst.returncode == 0, inst.stderr[-2000:]
    shipped = site / "zswarm" / "scenarios"
    assert {p.name for p in shipped.glob("*.toml")} >= {"paper_potential.toml", "swarm_10.toml",
                                                         "swarm_100.toml", "scattered_12.toml"}
    env = dict(os.environ, PYTHONPATH=str(site))       # the wheel's zswarm comes first
    where = subprocess.run([sys.executable, "-c", "import zswarm.benches.bench as b; print(b.SCEN)"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert where.returncode == 0 and where.stdout.strip() == str(shipped), where.stderr[-2000:]
    if not os.environ.get("ZSWARM_PURE"):          # its compiled modules are the ones in use
        used = subprocess.run([sys.executable, "-c", "from zswarm.protocol.compiled import GROUPS, compiled; "
                               "print(all(compiled(p, n) for p, (_, ns) in GROUPS.items() for n in ns))"],
                              cwd=tmp_path,
                              env=env, capture_output=True, text=True, timeout=120)
        assert used.stdout.split() == ["True"], used.stderr[-2000:]
    listed = subprocess.run([sys.executable, "-m", "zswarm.cli", "scenarios"], cwd=tmp_path,
                            env=env, capture_output=True, text=True, timeout=120)
    assert listed.returncode == 0, listed.stderr[-2000:]
    assert "paper_potential.toml" in listed.stdout and "Paper Figure 5" in listed.stdout
    mine = tmp_path / "mine"
    copied = subprocess.run([sys.executable, "-m", "zswarm.cli", "scenarios", "--copy", str(mine)],
                            cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert copied.returncode == 0, copied.stderr[-2000:]
    assert sorted(p.name for p in mine.glob("*.toml")) == sorted(p.name for p in shipped.glob("*.toml"))
    out = tmp_path / "run"
    run = subprocess.run([sys.executable, "-m", "zswarm.cli", "run",
                          str(mine / "paper_potential.toml"), "--out", str(out), "--set",
                          "max_time_s=1", "--no-replay", "--no-figures"], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert json.loads((out / "summary.json").read_text())["ticks"] == 20
