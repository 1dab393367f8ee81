"""`zswarm bench --quick` produces every figure (the figures are reported, not asserted)."""
import json

from tests.conftest import zswarm

FIGURES = ["transport_rtt_us", "udp_rtt_us", "lockstep_ticks_per_s", "lockstep_overhead_ratio",
           "centralized_ticks_per_s", "centralized_over_lockstep", "lockstep_tick_ms_by_n",
           "lockstep_growth_exponent", "realtime_by_n", "max_n_at_50hz", "ready_s_n100",
           "plain_tick_ms_by_n", "tick_over_plain_by_n", "cpu_ms_per_robot_tick_by_n",
           "plain_cpu_ms_per_robot_tick_by_n"]


def test_quick_bench_produces_every_figure(tmp_path):
    path = tmp_path / "bench.json"
    proc = zswarm("bench", "--quick", "--json", str(path), timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    fig = json.loads(path.read_text())
    assert set(FIGURES) <= set(fig)
    for key in ("transport_rtt_us", "udp_rtt_us", "lockstep_ticks_per_s", "lockstep_overhead_ratio",
                "centralized_ticks_per_s"):
        assert isinstance(fig[key], float) and fig[key] > 0, key
    assert set(fig["lockstep_tick_ms_by_n"]) == {"3", "10"}
    rt = fig["realtime_by_n"]["10"]
    for key in ("pose_age_ms_p50", "pose_age_ms_p99", "late_command_share", "cpu_cores", "pss_mb_per_robot"):
        assert rt[key] is not None and rt[key] >= 0, key
    for name in FIGURES[:6]:
        assert name in proc.stdout
    for key in FIGURES[-4:]:                     # the plain loop beside each lockstep figure
        assert set(fig[key]) == {"3", "10"} and all(v > 0 for v in fig[key].values()), key
    import statistics
    rounds = fig["tick_over_plain_rounds_by_n"]["10"]      # a zswarm run and a plain one, side by side
    assert len(rounds) == 2 and fig["tick_over_plain_by_n"]["10"] == statistics.median(rounds)
    assert all(r > 0 for r in rounds + fig["cpu_over_plain_rounds_by_n"]["3"])
    assert "median of 2 rounds" in proc.stdout
    assert "soak_n30" not in fig                  # left out of --quick


def test_trace_prints_where_a_tick_goes():
    proc = zswarm("bench", "--trace", timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = {ln.split()[0]: ln.split()[1:3] for ln in proc.stdout.splitlines()[2:] if ln.strip()}
    for segment in ("world_step", "state_puts", "state_to_robot", "law", "command_to_world",
                    "world_alone", "recording", "tick"):
        p50, p99 = map(float, lines[segment])
        assert 0 < p50 <= p99, segment


def test_the_plain_loop_on_a_wall_clock_measures_what_a_realtime_run_does():
    """The realtime baseline (plain_realtime_10hz_n100 of a full bench), small: at 10 Hz a
    robot decides before its neighbours' poses of the same tick come, so the pose it holds
    is one tick old; the transport takes milliseconds; robots keep up."""
    from zswarm.benches import bench
    fig = bench.plain_realtime(3, 0.1, 2.0)
    assert fig["n"] == 3 and fig["ticks"] == 20
    assert 80.0 <= fig["pose_age_ms_p50"] <= 200.0, fig
    assert fig["pose_age_ms_p50"] <= fig["pose_age_ms_p99"]
    assert 0.0 < fig["transit_ms_p50"] < 50.0 and fig["transit_ms_p50"] <= fig["transit_ms_p99"]
    assert 0.0 <= fig["late_command_share"] <= 0.2 and fig["tick_overruns"] >= 0
    assert fig["cpu_cores"] > 0 and fig["pss_mb_per_robot"] > 1.0
