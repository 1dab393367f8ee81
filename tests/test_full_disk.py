"""A run whose disk fills up: one line naming the file, exit 1, every process gone, no
traceback, and nothing in the run directory claiming to be complete (the summary, where it
could still be written, says failed with the reason). A 400 KB tmpfs as --out; skipped
with its reason where this host does not let the test mount one."""
import json
import os
import subprocess
import sys
import time

import pytest

from tests.conftest import ROOT, SCENARIOS

PAPER = os.path.join(SCENARIOS, "paper_potential.toml")


@pytest.fixture
def tiny(tmp_path):
    where = tmp_path / "tiny"
    where.mkdir()
    mount = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=400k", "tmpfs", str(where)],
                           capture_output=True, text=True)
    if mount.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {mount.stderr.strip() or mount.returncode}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def ours(path) -> list[str]:
    """Processes whose command line names ``path``."""
    found = []
    for pid in os.listdir("/proc"):
        if pid.isdigit():
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as fh:
                    cmd = fh.read().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if str(path) in cmd and "pytest" not in cmd:
                found.append(f"{pid}: {cmd[:120]}")
    return found


def test_a_full_disk_fails_the_run_in_one_line(tiny):
    out = tiny / "run"
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "zswarm.cli", "run", PAPER, "--out", str(out),
                           "--set", "max_time_s=300", "--set", "target.position_m=[1000,1000]",
                           "--no-figures", "--quiet"], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    took_s = time.monotonic() - t0
    text = proc.stdout + proc.stderr
    assert proc.returncode == 1, text[-3000:]
    assert "Traceback" not in text, text[-3000:]
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("zswarm: error:")]
    assert len(errors) == 1, proc.stderr[-3000:]
    # the first file that could not be written, named (the run's trajectory fills it first)
    assert errors[0] == f"zswarm: error: run failed: out of disk space writing {out}/trajectory.csv"
    time.sleep(0.5)
    assert ours(out) == [], ours(out)                       # every process gone
    # nothing claims to be complete: no summary, or one that says failed and why
    summary = out / "summary.json"
    if summary.exists():
        s = json.loads(summary.read_text())
        assert s["status"] == "failed" and "out of disk space" in s["reason"], s.get("reason")
    with open(out / "trajectory.csv", "rb") as fh:
        assert fh.read().endswith(b"\n")                  # whole rows only
    assert not (out / "trajectory.parquet").exists()
    assert not [f for f in os.listdir(out) if f.startswith(".tmp")]
    assert took_s < 60, took_s
