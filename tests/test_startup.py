"""Start-up: a robot that never comes up, many robots at once, a user's own law."""
import os
import time

from tests.conftest import SCENARIOS, load_summary, zswarm

PAPER = os.path.join(SCENARIOS, "paper_potential.toml")


def test_robot_that_never_comes_up_is_named_and_nothing_is_left(tmp_path):
    out = tmp_path / "never"
    t0 = time.monotonic()
    proc = zswarm("run", PAPER, "--out", str(out), "--set", 'formation.law="tests.laws.never_ready:law"',
                  "--set", "runtime.ready_timeout_s=10", "--no-figures", timeout=120)
    assert time.monotonic() - t0 < 60
    assert proc.returncode == 1
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("zswarm: error:")]
    assert len(errors) == 1 and "robot-1" in errors[0] and "10 s" in errors[0], proc.stderr
    s = load_summary(str(out))
    assert s["status"] == "failed"
    for p in s["processes"].values():
        assert p["exit_code"] is not None               # every child reaped


def test_unknown_user_law_is_invalid_input(tmp_path):
    proc = zswarm("run", PAPER, "--out", str(tmp_path / "x"), "--set", 'formation.law="nosuch.mod:law"')
    assert proc.returncode == 2 and "formation.law" in proc.stderr
    assert not (tmp_path / "x").exists()


def test_user_law_runs_in_every_robot(tmp_path):
    out = str(tmp_path / "mine")
    proc = zswarm("run", PAPER, "--out", out, "--set", 'formation.law="tests.laws.mine:law"',
                  "--set", "params.scale=1.0", "--set", "max_time_s=2", "--no-figures", "--quiet")
    assert proc.returncode == 0, proc.stderr
    with open(os.path.join(out, "diagnostics.csv")) as fh:
        modes = {line.split(",")[8] for line in list(fh)[1:]}
    assert modes == {"mine"}
