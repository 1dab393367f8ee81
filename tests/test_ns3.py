"""network.model = "ns3" and the embedded radio checked against it (pip install 'zswarm[ns3]').

CI installs the extra and sets ZSWARM_REQUIRE_NS3=1, so these fail there rather than skip
when ns-3 is missing. ns-3 loads once per process (20 to 40 s): the comparisons share the
test process's copy, the distributed run loads its own in the world process."""
import importlib.util
import math
import os

import numpy as np
import pytest
from conftest import SCENARIOS, load_summary, zswarm

import zswarm as api
from zswarm.experiments import radio_vs_ns3 as cmp
from zswarm.protocol import scenario as scn

HAVE_NS3 = importlib.util.find_spec("ns") is not None
if not HAVE_NS3 and os.environ.get("ZSWARM_REQUIRE_NS3"):
    raise RuntimeError("ZSWARM_REQUIRE_NS3 is set but ns-3 is not installed: pip install 'zswarm[ns3]'")
needs_ns3 = pytest.mark.skipif(not HAVE_NS3, reason="ns-3 not installed (pip install 'zswarm[ns3]')")
SWARM = os.path.join(SCENARIOS, "swarm_10.toml")
NS3 = ['network.model="ns3"', "max_time_s=2", "network.radio.rate_mbps=1"]


def test_ns3_refuses_what_it_cannot_run_in_one_line():
    with pytest.raises(scn.ScenarioError, match=r"network.radio.rate_mbps: ns-3's 802.11g has no rate 7"):
        scn.load(SWARM, ['network.model="ns3"', "network.radio.rate_mbps=7"])
    with pytest.raises(scn.ScenarioError, match=r"network.radio.slot_us: ns-3 uses its own 802.11g value"):
        scn.load(SWARM, ['network.model="ns3"', "network.radio.slot_us=9"])
    if not HAVE_NS3:
        with pytest.raises(scn.ScenarioError, match=r"needs ns-3, not installed here"):
            scn.load(SWARM, ['network.model="ns3"'])


@needs_ns3
@pytest.mark.slow
def test_delivery_against_distance_is_within_five_hundredths_of_ns3():
    """Two robots 0 to 150 m apart every 5 m, both sending, 600 ticks at each distance
    (1200 frames: the share's sampling error is ~0.014 at 0.5; 0.027 at worst here, 0.028
    with 1000 ticks): the embedded model's delivered share is within 0.05 of ns-3's at
    every distance."""
    for d_m in cmp.DISTANCES_M:
        xy = np.array([[0.0, 0.0], [d_m, 0.0]])
        ours = cmp.drive("radio", cmp.table(), xy, 600, 1)["share"]
        ns3 = cmp.drive("ns3", cmp.table(), xy, 600, 1)["share"]
        assert abs(ours - ns3) <= cmp.SHARE_TOL, (d_m, ours, ns3)


@needs_ns3
@pytest.mark.slow
@pytest.mark.parametrize("rate", [6.0, 1.0])
def test_crowds_share_and_median_delay_are_within_a_fifth_of_ns3(rate):
    """10, 30 and 50 robots at 20 Hz in a 20 m square: delivered share and median delay of
    the delivered within 20 % of ns-3's (ticks per size: the 10-robot median sits on the
    lone frame's delay, where half the deliveries are, so it takes more)."""
    for n, ticks in ((10, 400), (30, 100), (50, 60)):
        xy = cmp.crowd_places(n, 1)
        ours = cmp.drive("radio", cmp.table(rate_mbps=rate), xy, ticks, 1)
        ns3 = cmp.drive("ns3", cmp.table(rate_mbps=rate), xy, ticks, 1)
        for key in ("share", "delay_ms_p50"):
            assert abs(ours[key] / ns3[key] - 1.0) <= cmp.CROWD_TOL, (n, key, ours[key], ns3[key])
    assert ours["share"] < 0.5                  # 50 robots: the channel, not the law, loses


@needs_ns3
@pytest.mark.slow
def test_an_ns3_run_reproduces_and_real_processes_equal_the_in_process_run(tmp_path):
    out = str(tmp_path / "proc")
    proc = zswarm("run", SWARM, "--out", out, *[x for s in NS3 for x in ("--set", s)], "--no-figures",
                  "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "the world is loading ns-3" in proc.stderr and "materialize" not in proc.stderr
    runs = [api.run(SWARM, tmp_path / f"q{k}", in_process=True, overrides=NS3) for k in (0, 1)]
    for name in ("trajectory.csv", "diagnostics.csv", "links.csv"):
        blobs = [open(os.path.join(p, name), "rb").read() for p in (out, runs[0].path, runs[1].path)]
        assert blobs[0] == blobs[1] == blobs[2], name
    net = load_summary(out)["network"]
    assert net["model"] == "ns3" and net["watched_frames"] > 0
    assert set(net["watched_drops"]) == {"lost"} and net["watched_drops"]["lost"] > 0
    assert 0.3 < net["watched_delivered_share"] < 1.0 and not math.isnan(net["watched_delivered_share"])
