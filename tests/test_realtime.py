"""The realtime clock: the world steps at wall rate, robots answer with what has arrived."""
import os

from tests.conftest import SCENARIOS, load_summary, zswarm


def test_realtime_run_measures_pose_age_and_late_commands(tmp_path):
    out = str(tmp_path / "rt")
    proc = zswarm("run", os.path.join(SCENARIOS, "paper_potential.toml"), "--out", out,
                  "--set", 'clock="realtime"', "--set", "max_time_s=3", "--set", "network.delay_ms=20",
                  "--no-figures", "--quiet")
    assert proc.returncode == 0, proc.stderr
    s = load_summary(out)
    assert s["clock"] == "realtime" and s["ticks"] == 60
    assert s["wall_time_s"] >= 0.9 * s["sim_time_s"]          # stepped at wall rate
    rt = s["realtime"]
    total = (rt["commands_on_time"] + sum(rt["commands_late_by_ticks"].values())
             + rt["ticks_without_new_command"])
    assert total >= 3 * 59 and 0.0 <= rt["late_command_share"] < 0.5
    late = sum(rt["commands_late_by_ticks"].values())
    # the share counts each robot-tick once: one that a late command missed, or none came for
    assert rt["robot_ticks"] == 3 * 59
    assert rt["ticks_without_own_command"] >= max(late, rt["ticks_without_new_command"])
    assert rt["late_command_share"] == rt["ticks_without_own_command"] / rt["robot_ticks"]
    late_events = [e for e in s["events"] if e["kind"] == "late-command"]
    assert len(late_events) == min(late, 200)      # each late command logged, up to a cap
    # tick 0 is the start-up round: the world waits for every first command, and its wall
    # clock starts when the last is in, so no command of tick 0 is ever late
    assert not [e for e in late_events if "for tick 0 came" in e["text"]], late_events[:3]
    for link in s["links"].values():
        # the pose used is at least the emulated 20 ms old, plus real transport time
        assert link["age_ms_p50"] > 20.0 and link["transit_ms_p50"] > 0.0
        assert link["delay_ms_mean"] >= 20.0
