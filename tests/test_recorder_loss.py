"""The recorder is a process of its own: killed mid-run, the run goes on and its files are
whole, the summary says the replay is incomplete (why, and the last tick it holds), the CLI
says it in one line and `zswarm replay --check` names it. On SIGTERM it writes what it was
sent and goes."""
import json
import os
import signal
import subprocess
import sys
import time

from tests.conftest import ROOT, SCENARIOS, load_summary
from tests.test_interrupt import wait_for_ticks
from zswarm.world.recorder import WRITE_EVERY_TICKS

PAPER = os.path.join(SCENARIOS, "paper_potential.toml")
# the recorder writes every WRITE_EVERY_TICKS: killed 300 ticks after its first write, some
# are in the file before it dies, and the run goes on 100 ticks after its second
TICKS = 2 * WRITE_EVERY_TICKS + 100
KILL_AT = WRITE_EVERY_TICKS + 300
LONG = ["--set", f"max_time_s={TICKS * 0.05:g}", "--set", "target.position_m=[1000,1000]",
        "--no-figures"]


def recorder_of(out: str) -> int:
    pids = subprocess.run(["pgrep", "-f", f"zswarm.world.recorder {out}/replay.rrd"],
                          capture_output=True, text=True).stdout.split()
    assert len(pids) == 1, pids
    return int(pids[0])


def start(out: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "zswarm.cli", "run", PAPER, "--out", out,
                             *LONG], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def test_a_recorder_killed_mid_run_is_said_and_the_run_goes_on(tmp_path):
    out = str(tmp_path / "run")
    run = start(out)
    wait_for_ticks(out, KILL_AT, timeout_s=120)
    os.kill(recorder_of(out), signal.SIGKILL)
    stdout, stderr = run.communicate(timeout=300)
    assert run.returncode == 0, stderr[-2000:]
    s = load_summary(out)
    assert s["status"] == "timeout" and s["ticks"] == TICKS      # the run went on to its end
    replay = s["replay"]
    assert replay["complete"] is False and "killed by signal 9" in replay["reason"], replay
    assert replay["last_tick"] is not None and WRITE_EVERY_TICKS - 1 <= replay["last_tick"] < KILL_AT
    lines = [ln for ln in stdout.splitlines() if ln.startswith("replay: incomplete")]
    assert len(lines) == 1 and "killed by signal 9" in lines[0], stdout[-2000:]
    check = subprocess.run([sys.executable, "-m", "zswarm.cli", "replay", out, "--check"],
                           cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert check.returncode != 0
    assert "incomplete: the recorder process was killed by signal 9" in check.stdout + check.stderr


def test_a_recorder_given_sigterm_writes_what_it_was_sent_and_goes(tmp_path):
    out = str(tmp_path / "run")
    run = start(out)
    wait_for_ticks(out, KILL_AT, timeout_s=120)
    pid = recorder_of(out)
    os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and os.path.exists(f"/proc/{pid}"):
        with open(f"/proc/{pid}/stat") as fh:
            if fh.read().split()[2] == "Z":
                break
        time.sleep(0.05)
    gone_s = 10 - (deadline - time.monotonic())
    run.communicate(timeout=300)
    assert run.returncode == 0
    assert gone_s < 10, "the recorder did not end on SIGTERM"
    replay = load_summary(out)["replay"]
    assert replay["complete"] is False and replay["last_tick"] is not None
    # what it held when told to go is in the file: every tick up to the last it wrote
    from zswarm.views.replay import contents
    info = contents(os.path.join(out, "replay.rrd"))
    assert info["entities"]["/map/robots/1"]["rows"] == replay["last_tick"] + 1
    assert json.loads(json.dumps(replay))          # plain JSON


def test_a_stalled_recorder_cannot_grow_the_world_and_is_given_up_in_one_line(tmp_path):
    """A recorder that stops reading (SIGSTOP) used to have the world queue every batch for
    it without bound; now the world holds QUEUE_TICKS of them, then gives the replay up
    (said, and in the summary) and runs to its end without waiting for the recorder."""
    from zswarm.world.recorder import QUEUE_TICKS
    out = str(tmp_path / "run")
    # past the queue, the pipe to the recorder holds some batches too (a socket pair's
    # buffers, a few hundred kB: about 13 batches of 100 ticks of 3 robots)
    ticks = QUEUE_TICKS + 3000
    run = subprocess.Popen([sys.executable, "-m", "zswarm.cli", "run", PAPER, "--out", out,
                            "--set", f"max_time_s={ticks * 0.05:g}", "--set", "target.position_m=[1000,1000]",
                            "--no-figures", "--no-mcap"],
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_ticks(out, 200, timeout_s=120)
    stopped = recorder_of(out)
    os.kill(stopped, signal.SIGSTOP)
    try:
        stdout, stderr = run.communicate(timeout=300)
    finally:
        try:
            os.kill(stopped, signal.SIGCONT)
        except ProcessLookupError:
            pass
    assert run.returncode == 0, stderr[-2000:]
    s = load_summary(out)
    assert s["status"] == "timeout" and s["ticks"] == ticks
    replay = s["replay"]
    batches = QUEUE_TICKS // 100
    assert replay["complete"] is False and replay["reason"] == (
        f"the recorder fell {batches} batches behind (it stopped reading): the rest of the replay "
        "was dropped"), replay
    lines = [ln for ln in stdout.splitlines() if ln.startswith("replay: incomplete")]
    assert len(lines) == 1 and f"fell {batches} batches behind" in lines[0], stdout[-2000:]
