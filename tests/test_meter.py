"""The world's memory series: the peak of each 1000 ticks, sampled every 100 (a sample once
per 1000 ticks caught a random phase of the recorder's write cycle)."""
import os

from zswarm.protocol import scenario as scn
from zswarm.protocol.config import world_config
from zswarm.world.meter import MEMORY_EVERY_TICKS, Meter

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_memory_series_keeps_each_windows_peak():
    meter = Meter(world_config(scn.load(os.path.join(HERE, "scenarios", "paper_potential.toml"))))
    meter.recorder_pid = os.getpid()          # a process whose memory the test moves
    meter.loop_started()
    for tick in range(1, 3 * MEMORY_EVERY_TICKS + 251):
        if tick == 1150:
            held = bytearray(200 * 1024 * 1024)   # 200 MB, touched (zeroed), for 100 ticks
        elif tick == 1250:
            del held                               # and let go
        meter.tick_done(tick - 1, tick)
    meter.loop_ended(3 * MEMORY_EVERY_TICKS + 250)
    m = meter.memory
    assert m["ticks"] == [1000, 2000, 3000, 3250]    # one entry a window, and the last ticks
    first, with_peak, after = m["recorder_rss_mb"][:3]
    # the 200 MB held between samples of one window shows in that window's entry only
    assert with_peak - first > 150 and with_peak - after > 150
    assert all(w > 0 for w in m["world_rss_mb"])
