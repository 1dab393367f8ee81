"""The live view (--view-url) against a real rerun gRPC server started here (the binary
that ships with rerun-sdk, headless: `rerun --port P --save FILE` writes what it receives),
and the figure formats."""
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

import zswarm as zswarm_api
from tests.conftest import ROOT, SCENARIOS, free_port, zswarm
from tests.test_interrupt import wait_for_ticks
from zswarm.views.replay import contents
from zswarm.world.live import check_url


def start_server(path):
    """A rerun gRPC server that saves every message it receives to ``path``; its URL."""
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "rerun_cli", "--port", str(port), "--save", str(path)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=dict(os.environ, RUST_LOG="off"), start_new_session=True)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return proc, f"rerun+http://127.0.0.1:{port}/proxy"
        assert proc.poll() is None, "the rerun server exited at start"
        time.sleep(0.1)
    proc.kill()
    raise AssertionError("the rerun server never listened")


def stop_server(proc):
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)


def same_bytes(a, b, name="trajectory.csv"):
    with open(os.path.join(a, name), "rb") as fa, open(os.path.join(b, name), "rb") as fb:
        return fa.read() == fb.read()


def ticked(info):
    return {e: v["rows"] for e, v in info["entities"].items() if v["rows"]}


def test_the_server_gets_every_entity_of_the_run_and_the_run_is_the_same(paper_potential_run, tmp_path):
    _, reference = paper_potential_run
    server, url = start_server(tmp_path / "live.rrd")
    try:
        out = str(tmp_path / "viewed")
        proc = zswarm("run", os.path.join(SCENARIOS, "paper_potential.toml"), "--out", out,
                      "--view-url", url, "--no-figures", "--quiet")
        assert proc.returncode == 0, proc.stderr
    finally:
        stop_server(server)
    assert same_bytes(out, reference)
    live, file = contents(str(tmp_path / "live.rrd")), contents(os.path.join(out, "replay.rrd"))
    assert ticked(live) == ticked(file) == ticked(contents(os.path.join(reference, "replay.rrd")))
    assert ticked(live)["/map/robots/1"] > 700            # every tick of the run
    assert live["events"] == file["events"] and any("arrival" in t for _, t in live["events"])
    assert live["recording_ids"] == file["recording_ids"]


def test_a_viewer_that_goes_away_mid_run_changes_nothing(tmp_path):
    """A viewer killed mid-run: the run goes on to its end, its files are the in-process
    reference's bytes, the replay file has every tick and the viewer not. (6,000 ticks: a
    run of the paper's 1,106 was over before a SIGINTed viewer had gone.)"""
    sets = ["max_time_s=300", "target.position_m=[1000,1000]"]
    sc = zswarm_api.load_scenario(os.path.join(SCENARIOS, "paper_leader_follower.toml"), sets)
    reference = str(tmp_path / "reference")
    zswarm_api.run(sc, reference, in_process=True)
    live = tmp_path / "live.rrd"
    server, url = start_server(live)
    out = str(tmp_path / "viewed")
    run = subprocess.Popen([sys.executable, "-m", "zswarm.cli", "run",
                            os.path.join(SCENARIOS, "paper_leader_follower.toml"), "--out", out,
                            "--view-url", url, "--no-figures", "--quiet",
                            *[a for v in sets for a in ("--set", v)]],
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for_ticks(out, 300)                       # of 6000
        assert run.poll() is None
        # the viewer goes away mid-run, at once (its whole group: `python -m rerun_cli`
        # runs the server binary as a child of its own)
        os.killpg(server.pid, signal.SIGKILL)
        server.wait(10)
        _, err = run.communicate(timeout=600)
    finally:
        if run.poll() is None:
            run.kill()
        if server.poll() is None:
            server.kill()
    assert run.returncode == 0, err
    assert same_bytes(out, reference)
    try:                  # the viewer may have had nothing yet: its feeder starts with the run
        got = ticked(contents(str(live))).get("/map/robots/1", 0)
    except Exception:     # "No recording store found", or a file cut where it was killed
        got = 0
    total = ticked(contents(os.path.join(out, "replay.rrd")))["/map/robots/1"]
    assert total == 6000 and got < total              # the file has every tick; the viewer not


def test_an_absent_viewer_costs_the_run_nothing(tmp_path):
    short = ["max_time_s=10"]
    reference = zswarm_api.run(os.path.join(SCENARIOS, "paper_lphi_only.toml"), tmp_path / "ref",
                               overrides=short, in_process=True).path
    out = str(tmp_path / "viewed")
    proc = zswarm("run", os.path.join(SCENARIOS, "paper_lphi_only.toml"), "--out", out,
                  "--set", short[0], "--view-url", f"127.0.0.1:{free_port()}", "--no-figures", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert same_bytes(out, reference) and same_bytes(out, reference, "diagnostics.csv")
    assert "Traceback" not in proc.stderr


def test_view_urls_are_checked_and_completed():
    assert check_url("9876") == "rerun+http://127.0.0.1:9876/proxy"
    assert check_url("lab-pc:9000") == "rerun+http://lab-pc:9000/proxy"
    assert check_url("rerun+https://h:1/proxy") == "rerun+https://h:1/proxy"
    for bad in ("http://h:1/proxy", "rerun+http://h:1/other", "rerun+http:///proxy"):
        with pytest.raises(ValueError, match="not a rerun viewer URL"):
            check_url(bad)


@pytest.mark.parametrize("args, message", [
    (["--view-url", "http://x:1/"], "not a rerun viewer URL"),
    (["--view-url", "9876", "--no-replay"], "need the replay"),
    (["--format", "png,jpg"], "unknown figure format 'jpg' (known: png, pdf, svg)"),
])
def test_bad_view_and_format_options_are_one_line_and_leave_no_run(tmp_path, args, message):
    out = tmp_path / "never"
    proc = zswarm("run", os.path.join(SCENARIOS, "paper_potential.toml"), "--out", str(out), *args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert not out.exists()


def test_view_without_a_display_says_so_in_one_line(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = zswarm("run", os.path.join(SCENARIOS, "paper_potential.toml"), "--out",
                  str(tmp_path / "never"), "--view", env=env)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "no display here for a viewer" in proc.stderr
    assert not (tmp_path / "never").exists()


def test_report_writes_vector_figures_with_text_kept(paper_potential_run):
    _, out = paper_potential_run
    proc = zswarm("report", out, "--format", "pdf")
    assert proc.returncode == 0, proc.stderr
    pdf = os.path.join(out, "figures", "trajectories.pdf")
    assert pdf in proc.stdout.split("\n")
    with open(pdf, "rb") as fh:
        data = fh.read()
    assert data.startswith(b"%PDF") and b"/FontFile2" in data     # TrueType: text stays text


def test_the_viewer_view_starts_listens_on_loopback_only():
    """rerun's viewer binds every interface unless told: --view's own binds loopback."""
    from zswarm.world import live
    cmd = live.viewer_command(9876)
    assert cmd[cmd.index("--bind") + 1] == "127.0.0.1" and cmd[cmd.index("--port") + 1] == "9876"
