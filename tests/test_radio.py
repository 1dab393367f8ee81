"""network.model = "radio": the channel as a pure function (zswarm.protocol.links.radio),
its keys at load, and a swarm on it through real processes (the same bytes in process)."""
import csv
import math
import os

import numpy as np
import pytest
from conftest import SCENARIOS, load_summary, zswarm

import zswarm as api
from zswarm.protocol import scenario as scn
from zswarm.protocol.links import radio

DEFAULTS = scn._table({}, radio.KEYS, "network.radio.")
POSE_BYTES = 120


def channel(n, seed=1, **over):
    return radio.channel(dict(DEFAULTS, **over), n, seed=seed, dt_s=0.05)


def run(ch, xy, ticks, n_live=None):
    """Every frame decided over ``ticks`` ticks: a list of Decided."""
    n = len(xy)
    live = np.ones(n, bool) if n_live is None else np.arange(n) < n_live
    out = []
    for k in range(ticks):
        out += ch.offer(k, xy, [POSE_BYTES] * n, live) + ch.advance()
    return out


def share(decided, n):
    got = sum(int((d.cause == 0).sum()) - 1 for d in decided)
    return got / (len(decided) * (n - 1))


def pair(d_m):
    return np.array([[0.0, 0.0], [d_m, 0.0]])


def test_delivery_falls_with_distance_on_the_default_channel():
    shares = [share(run(channel(2), pair(d), 300), 2) for d in (10, 50, 100, 150, 250)]
    assert shares[0] > 0.95 and shares[-1] < 0.05
    assert all(a > b for a, b in zip(shares, shares[1:], strict=False)), shares


def test_without_fading_a_lone_frame_is_received_exactly_within_the_sensitivity_range():
    """Path loss alone: P = tx - ref - 10 n log10(d) >= sensitivity <=> d <= d*; at the SNR
    there (12 dB over the noise) the error rate of a 184-byte frame is ~0."""
    over = {"fading": "none", "shadowing_db": 0.0}
    p = radio.RadioParams.of(dict(DEFAULTS, **over))
    edge = 10 ** ((p.tx_power_dbm - p.reference_loss_db - p.sensitivity_dbm) / (10 * p.path_loss_exponent))
    inside = run(channel(2, **over), pair(edge * 0.99), 40, n_live=1)
    outside = run(channel(2, **over), pair(edge * 1.01), 40, n_live=1)
    assert all(d.cause[1] == radio.DELIVERED for d in inside) and len(inside) == 40
    assert all(d.cause[1] == radio.SIGNAL for d in outside) and len(outside) == 40


def test_a_lone_senders_delay_is_difs_airtime_and_propagation():
    """On an idle medium a frame goes after DIFS (no backoff): delay = DIFS + airtime +
    d / c, exactly, at 802.11g's OFDM and DSSS preambles (ns-3's lone frame of 120 bytes
    at 10 m: 328 us at 6 Mbit/s and 1714 us at 1 Mbit/s)."""
    for rate, ns3_us in ((6.0, 328.0), (1.0, 1714.0)):
        over = {"fading": "none", "shadowing_db": 0.0, "rate_mbps": rate}
        p = radio.RadioParams.of(dict(DEFAULTS, **over))
        want = p.difs_us * 1e-6 + p.airtime_s(POSE_BYTES) + 10.0 / radio.LIGHT_MPS
        delays = [float(d.delay_s[1]) for d in run(channel(2, **over), pair(10.0), 50, n_live=1)]
        assert len(delays) == 50 and all(abs(x - want) < 1e-12 for x in delays)
        assert abs(want * 1e6 - ns3_us) < 10.0


def test_contention_fifty_robots_at_one_mbps_get_less_than_ten():
    rng = np.random.default_rng(5)
    ten = share(run(channel(10, rate_mbps=1.0), rng.uniform(0, 20, (10, 2)), 60), 10)
    fifty = share(run(channel(50, rate_mbps=1.0), rng.uniform(0, 20, (50, 2)), 60), 50)
    assert fifty < ten - 0.1, (ten, fifty)


def test_a_saturated_channel_fills_the_queues_and_every_frame_is_decided_once_in_order():
    """10 robots at 0.05 Mbit/s offer ~6 times the channel's airtime: the queues overflow
    (cause queue) and delays exceed a tick; still each frame is decided once, at every other
    robot, and each sender's frames come in their ticks' order."""
    n, ticks = 10, 40
    ch = channel(n, rate_mbps=0.05, queue_frames=3)
    decided = run(ch, np.random.default_rng(2).uniform(0, 10, (n, 2)), ticks)
    queue = [d for d in decided if (d.cause == radio.QUEUE).any()]
    assert queue and all((np.delete(d.cause, d.src) == radio.QUEUE).all() for d in queue)
    delivered = [x for d in decided for x in np.delete(d.delay_s, d.src) if not math.isnan(x)]
    assert max(delivered) > 0.05
    seen = {}
    for d in decided:
        assert d.seq not in seen.setdefault(d.src, [])
        assert not seen[d.src] or d.seq > seen[d.src][-1]
        seen[d.src].append(d.seq)
    # the frames not yet out: queued, on the air, or dropped and held behind older frames
    pending = sum(len(q) for q in ch.queues) + len(ch.on_air) + sum(len(h) for h in ch._held)
    assert len(decided) + pending == n * ticks


def test_hidden_senders_collide_at_the_receiver_between_them():
    """Two senders 120 m apart (each below the other's carrier sense) and a receiver midway:
    queued at once, their 265 us frames overlap (backoffs differ by at most 135 us), and
    at 0 dB SINR 6 Mbit/s fails: collisions; alone, each one arrives (SNR 16 dB)."""
    over = {"fading": "none", "shadowing_db": 0.0, "offer_spread_ms": 0.0}
    xy = np.array([[0.0, 0.0], [120.0, 0.0], [60.0, 0.0]])
    both = run(channel(3, **over), xy, 20, n_live=2)
    assert all(d.cause[2] == radio.COLLISION for d in both)
    alone = run(channel(3, **over), xy, 20, n_live=1)
    assert all(d.cause[2] == radio.DELIVERED for d in alone)


def test_equal_seeds_decide_alike_and_another_seed_differs():
    xy = np.random.default_rng(0).uniform(0, 40, (8, 2))

    def key(seed):
        return [(d.src, d.seq, tuple(d.cause.tolist()), tuple(np.nan_to_num(d.delay_s, nan=-1).tolist()))
                for d in run(channel(8, seed=seed), xy, 30)]
    assert key(3) == key(3)
    assert key(3) != key(4)


def test_bad_radio_keys_are_refused_in_one_line():
    base = os.path.join(SCENARIOS, "swarm_10.toml")
    with pytest.raises(scn.ScenarioError, match=r"unknown key 'network.radio.power_dbm'"):
        scn.load(base, ["network.radio.power_dbm=10"])
    with pytest.raises(scn.ScenarioError, match=r"network.model: expected one of 'links', 'radio'"):
        scn.load(base, ['network.model="wifi"'])
    with pytest.raises(scn.ScenarioError, match=r"network.radio.rate_mbps: expected a value > 0"):
        scn.load(base, ["network.radio.rate_mbps=0"])


RADIO = ["--set", 'network.model="radio"', "--set", "max_time_s=6", "--set", "network.radio.rate_mbps=1",
         "--no-figures", "--quiet"]


@pytest.fixture(scope="module")
def radio_run(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("radio") / "swarm_10")
    proc = zswarm("run", os.path.join(SCENARIOS, "swarm_10.toml"), "--out", out, *RADIO)
    assert proc.returncode == 0, proc.stderr
    return out


def test_a_radio_run_through_real_processes_has_the_in_process_bytes(radio_run, tmp_path):
    sets = [a for a in RADIO[:6] if a != "--set"]
    quick = api.run(os.path.join(SCENARIOS, "swarm_10.toml"), tmp_path / "q", in_process=True,
                    overrides=sets)
    for name in ("trajectory.csv", "diagnostics.csv", "links.csv"):
        with open(os.path.join(radio_run, name), "rb") as a, open(os.path.join(quick.path, name), "rb") as b:
            assert a.read() == b.read(), name
    links = api.run(os.path.join(SCENARIOS, "swarm_10.toml"), tmp_path / "l", in_process=True,
                    overrides=["max_time_s=6"])
    with open(os.path.join(links.path, "trajectory.csv"), "rb") as a, \
            open(os.path.join(quick.path, "trajectory.csv"), "rb") as b:
        assert a.read() != b.read()                  # the channel's losses change the run


def test_the_ledger_counts_the_channels_drops_per_link_and_by_distance(radio_run):
    s = load_summary(radio_run)
    net = s["network"]
    assert net["model"] == "radio" and net["settings"]["rate_mbps"] == 1.0
    drops = net["watched_drops"]
    assert drops["collision"] > 0
    assert net["watched_frames"] > 0 and 0.3 < net["watched_delivered_share"] < 1.0
    with open(os.path.join(radio_run, "links.csv"), newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {f"{r['from']}->{r['to']}" for r in rows} == set(s["links"])
    for r in rows:
        link = s["links"][f"{r['from']}->{r['to']}"]
        channel_drops = int(r["drop_signal"]) + int(r["drop_collision"]) + int(r["drop_queue"])
        # every drop at the robot is the channel's (no emulated faults in this run) ...
        assert int(r["dropped"]) == link["dropped"] and int(r["drop_fault"]) == 0
        # ... but the world also counts the last tick's frames, which no robot reports
        assert 0 <= channel_drops - link["dropped"] <= 1
        assert float(r["distance_m_mean"]) > 0
        # the channel's own delay (access, airtime at 1 Mbit/s: ~1.5 ms a frame, queueing)
        assert 1.0 < float(r["delay_ms_p50"]) <= float(r["delay_ms_p99"]) < 50.0
    assert sum(int(r["drop_collision"]) for r in rows) == drops["collision"]


def test_a_realtime_run_on_the_radio_takes_the_channels_word(tmp_path):
    """On the realtime clock the world's channel decides as in lockstep and each robot
    holds a pose until told its fate: the robots count the channel's drops, no more (no
    faults set), and the run ends without a contact."""
    out = str(tmp_path / "rt")
    proc = zswarm("run", os.path.join(SCENARIOS, "swarm_10.toml"), "--out", out, "--set", 'clock="realtime"',
                  "--set", 'network.model="radio"', "--set", "network.radio.rate_mbps=1",
                  "--set", "max_time_s=3", "--no-figures", "--quiet")
    assert proc.returncode == 0, proc.stderr
    s = load_summary(out)
    assert s["collisions"] == []
    net = s["network"]
    assert net["watched_frames"] > 0 and net["watched_drops"]["collision"] > 0
    dropped = sum(v["dropped"] for v in s["links"].values())
    delivered = sum(v["delivered"] for v in s["links"].values())
    assert delivered > 0 and 0 < dropped <= sum(net["watched_drops"].values())


def test_frames_starting_together_go_to_the_stronger_at_each_receiver():
    """Two frames that start in the same slot compete at each receiver (ns-3's preamble
    detection): the stronger is received where its SINR passes, the weaker is lost there
    (collision), and neither sender hears the other (both on the air)."""
    over = {"fading": "none", "shadowing_db": 0.0, "offer_spread_ms": 0.0}
    xy = np.array([[30.0, 0.0], [5.0, 0.0], [0.0, 0.0]])    # far sender, near sender, receiver
    decided = run(channel(3, **over), xy, 10, n_live=2)
    far = [d for d in decided if d.src == 0]
    near = [d for d in decided if d.src == 1]
    assert len(far) == len(near) == 10
    assert all(d.cause[2] == radio.COLLISION and d.cause[1] == radio.COLLISION for d in far)
    assert all(d.cause[2] == radio.DELIVERED and d.cause[0] == radio.COLLISION for d in near)


def test_a_backoff_counter_freezes_while_the_medium_is_busy_and_counts_on_after():
    """802.11's DCF: S2 and S3 queue during S1's frame and draw 5 and 2 slots; both count
    from DIFS after it, S3 goes after its 2 slots, S2 freezes with 3 left and goes 3 slots
    after DIFS following S3's frame (not 5: the slots it counted stay counted)."""
    over = {"fading": "none", "shadowing_db": 0.0, "offer_spread_ms": 0.0}
    p = radio.RadioParams.of(dict(DEFAULTS, **over))
    ch = channel(3, **over)
    xy = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]])
    ch.offer(0, xy, [POSE_BYTES] * 3, np.ones(3, bool))
    ready = [0.0, 100e-6, 150e-6]
    for s, backoff in ((0, 0), (1, 5), (2, 2)):                  # the draws, set for the test
        seq, _, size, _, post, *rows = ch.queues[s][0]
        ch.queues[s][0] = (seq, ready[s], size, backoff, post, *rows)
        ch.arrives[s] = ready[s]
    decided = {d.src: d for d in ch.advance()}
    air, slot, difs = p.airtime_s(POSE_BYTES), p.slot_us * 1e-6, p.difs_us * 1e-6
    end1 = difs + air
    end3 = end1 + difs + 2 * slot + air
    end2 = end3 + difs + 3 * slot + air
    prop = 5.0 / radio.LIGHT_MPS
    assert decided[0].delay_s[1] == pytest.approx(end1 + prop, abs=1e-9)
    assert decided[2].delay_s[0] == pytest.approx(end3 - ready[2] + prop, abs=1e-9)
    assert decided[1].delay_s[0] == pytest.approx(end2 - ready[1] + prop, abs=1e-9)


DISC = '''"""disc: a unit-disc channel (a link model added as one file): a pose reaches at once
every robot within range_m of its sender, and none beyond."""
import numpy as np

from zswarm.protocol.links.radio import Decided
from zswarm.protocol.schema import F, non_negative

CAUSES = ("range",)
KEYS = {"range_m": F("float", 3.0, non_negative)}
MEANINGS = {"range_m": "a pose reaches every robot within this distance of its sender"}
UNITS = {"range_m": "m"}


class Disc:
    def __init__(self, range_m, n):
        self.range_m, self.n, self.tick, self.live = range_m, n, -1, []
        self.dist = np.zeros((n, n))

    def offer(self, tick, xy, sizes, live):
        self.tick, self.live = tick, [k for k in range(self.n) if live[k]]
        self.dist = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
        return []

    def advance(self):
        out = []
        for k in self.live:
            near = self.dist[k] <= self.range_m
            near[k] = True
            out.append(Decided(src=k, seq=self.tick, delay_s=np.where(near, 0.0, np.nan),
                               cause=np.where(near, 0, 1)))
        self.live = []
        return out


def channel(table, n, *, seed, dt_s):
    return Disc(table["range_m"], n)
'''


def test_a_new_link_model_is_one_file_in_the_links_package(tmp_path):
    """zswarm laid out as installed, its protocol part copied: one file added to
    protocol/links. `zswarm keys` lists the model and its key, and real processes run
    on it: every pose delivered where every robot is in range, none where none is, each
    drop counted under the model's own cause."""
    import subprocess
    import sys

    from conftest import package_copy
    env = package_copy(tmp_path, ("protocol",), {"protocol/links/disc.py": DISC})
    cli = [sys.executable, "-m", "zswarm.cli"]
    keys = subprocess.run([*cli, "keys"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert keys.returncode == 0
    assert "network.disc.range_m" in keys.stdout and '"disc" (zswarm.protocol.links.disc)' in keys.stdout
    paper = os.path.join(SCENARIOS, "paper_potential.toml")
    for range_m, reach in ((100.0, True), (0.5, False)):
        out = str(tmp_path / f"run-{range_m:g}")
        done = subprocess.run([*cli, "run", paper, "--out", out, "--set", "max_time_s=3",
                               "--set", 'network.model="disc"', "--set", f"network.disc.range_m={range_m}",
                               "--no-figures", "--no-mcap", "--no-replay", "--quiet"],
                              cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr[-2000:]
        assert load_summary(out)["status"] in ("arrived", "timeout", "stalled")
        with open(os.path.join(out, "links.csv"), newline="") as fh:
            rows = list(csv.DictReader(fh))
        assert len(rows) == 6 and "drop_range" in rows[0]
        for r in rows:
            sent, delivered, by_range = int(r["sent"]), int(r["delivered"]), int(r["drop_range"])
            assert sent >= 59, r
            if reach:
                assert by_range == 0 and delivered == sent, r
            else:
                assert delivered == 0 and by_range >= sent - 1, r
