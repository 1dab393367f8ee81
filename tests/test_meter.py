"""The world's memory series: the peak of each window (the recorder's write cycle),
sampled every 100 ticks (a sample once per window caught a random phase of that cycle)."""
import os

from zswarm.protocol import scenario as scn
from zswarm.protocol.config import world_config
from zswarm.world.meter import MEMORY_EVERY_TICKS, Meter

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_memory_series_keeps_each_windows_peak():
    meter = Meter(world_config(scn.load(os.path.join(HERE, "scenarios", "paper_potential.toml"))))
    meter.recorder_pid = os.getpid()          # a process whose memory the test moves
    meter.loop_started()
    w = MEMORY_EVERY_TICKS
    for tick in range(1, 3 * w + 251):
        if tick == w + 150:
            held = bytearray(200 * 1024 * 1024)   # 200 MB, touched (zeroed), for 100 ticks
        elif tick == w + 250:
            del held                               # and let go
        meter.tick_done(tick - 1, tick)
    meter.loop_ended(3 * w + 250)
    m = meter.memory
    assert m["ticks"] == [w, 2 * w, 3 * w, 3 * w + 250]    # one entry a window, and the last ticks
    first, with_peak, after = m["recorder_rss_mb"][:3]
    # the 200 MB held between samples of one window shows in that window's entry only
    assert with_peak - first > 150 and with_peak - after > 150
    assert all(w > 0 for w in m["world_rss_mb"])


def test_the_trace_times_the_world_alone_from_the_last_command_to_the_next_first_state():
    """``world_alone``: the tick's last command in to the next tick's first state put (the
    part of a lockstep tick no robot works in), in ms, from the stamps the world keeps."""
    from zswarm.world.trace import TickTrace
    tr = TickTrace()
    ms = 1_000_000
    for rid, at in ((1, 10 * ms), (2, 14 * ms), (3, 12 * ms)):      # tick 5's commands in
        tr.command_in(5, rid, at)
    tr.command_in(5, 2, 30 * ms)                   # a repeat is not its arrival
    for rid, at in ((1, 17 * ms), (2, 16 * ms), (3, 18 * ms)):      # tick 6's states out
        tr.state_put(6, rid, at)
    tr.world_tick_done(5)
    tr.world_tick_done(6)                          # no commands of tick 6 yet: no value
    s = tr.summary()["world_alone"]
    assert s["n"] == 1 and s["p50_ms"] == 2.0      # 16 ms (first put) - 14 ms (last command)


def test_each_state_goes_out_before_the_next_is_built(monkeypatch):
    """The world puts a robot's state as soon as it is built (``WorldCore.each_state``), so
    the first robots start while the rest are built; the states are ``states()``'s."""
    from zswarm.protocol.messages import RobotState, decode
    from zswarm.world import core as world_core
    core = world_core.WorldCore(world_config(scn.load(os.path.join(HERE, "scenarios", "swarm_10.toml"))))
    order = []

    def record(**fields):                      # the core's RobotState, its building seen
        order.append(("built", fields["robot_id"]))
        return RobotState(**fields)

    sent = []

    class Put:                                 # what the meter calls on a publisher
        def put(self, data):
            sent.append(decode(data, RobotState))
            order.append(("put", sent[-1].robot_id))
    want = core.states()
    monkeypatch.setattr(world_core, "RobotState", record)
    Meter(core.config).publish(core.tick, core.each_state(), {rid: Put() for rid in core.ids})
    assert order == [(kind, rid) for rid in core.ids for kind in ("built", "put")]
    assert sent == want
