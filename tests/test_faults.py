"""Link-fault emulation: pure functions of (seed, link, sequence number)."""
import math

import pytest

from zswarm.protocol.config import LinkFaults, Partition
from zswarm.protocol.links.faults import CAUSES, KEPT, LINK_KEYS, Link, uniform
from zswarm.protocol.percentiles import percentile

BASE = {"delay_ms": 0.0, "jitter_ms": 0.0, "reorder": False, "loss": 0.0, "ge_p": 0.0, "ge_r": 1.0,
        "ge_loss_good": 0.0, "ge_loss_bad": 1.0, "duplicate": 0.0, "noise_position_m": 0.0,
        "noise_heading_rad": 0.0}
N = 20_000


def link(seed=7, src=1, dst=2, dt_s=0.05, partitions=(), **kw):
    assert set(kw) <= set(LINK_KEYS)
    parts = tuple(Partition(groups=tuple(tuple(g) for g in p["groups"]), start_s=p["start_s"],
                            end_s=p["end_s"]) for p in partitions)
    return Link(seed, src, dst, LinkFaults(values=dict(BASE, **kw)), dt_s, parts)


def test_draws_are_pure_functions_of_their_arguments():
    assert uniform(1, 2, 3, 4, 5) == uniform(1, 2, 3, 4, 5)
    assert len({uniform(1, 2, 3, k, 1) for k in range(1000)}) == 1000
    assert uniform(1, 2, 3, 4, 1) != uniform(1, 3, 2, 4, 1)      # directed links differ


@pytest.mark.parametrize("rate", [0.05, 0.2, 0.5])
def test_bernoulli_loss_inside_binomial_interval(rate):
    lost = sum(link(loss=rate).lost(k) for k in range(N))
    sd = math.sqrt(N * rate * (1 - rate))
    assert abs(lost - N * rate) < 3.9 * sd     # 99.99 % interval


def test_gilbert_elliott_rate_and_burst_length():
    p, r = 0.05, 0.25
    lk = link(ge_p=p, ge_r=r, ge_loss_good=0.0, ge_loss_bad=1.0)
    losses = [lk.lost(k) for k in range(N)]
    assert sum(losses) / N == pytest.approx(p / (p + r), abs=0.03)
    runs, cur = [], 0
    for x in losses:
        if x:
            cur += 1
        elif cur:
            runs.append(cur)
            cur = 0
    assert sum(runs) / len(runs) == pytest.approx(1 / r, rel=0.12)
    # with losses in the good state too: the mixture rate
    l2 = link(ge_p=p, ge_r=r, ge_loss_good=0.02, ge_loss_bad=0.6)
    expected = (r * 0.02 + p * 0.6) / (p + r)
    assert sum(l2.lost(k) for k in range(N)) / N == pytest.approx(expected, abs=0.02)


def test_partition_drops_exactly_its_links_and_ticks():
    part = [{"groups": [[1], [2, 3]], "start_s": 1.0, "end_s": 2.0}]
    cross = link(src=1, dst=2, partitions=part)
    inside = link(src=2, dst=3, partitions=part)
    dropped = [k for k in range(100) if cross.lost(k)]
    assert dropped == list(range(20, 40))                  # t in [1.0, 2.0) at dt 0.05
    assert not any(inside.lost(k) for k in range(100))
    back = link(src=3, dst=1, partitions=part)
    assert [k for k in range(100) if back.lost(k)] == list(range(20, 40))


def test_a_lost_pose_is_put_down_to_the_first_fault_that_loses_it():
    """Each fault that loses poses names its cause (loss, burst, partition); a pose is put
    down to the first of them, in the package's order, that loses it, and ``lost`` is
    exactly "has a cause"."""
    assert CAUSES[:2] == ("channel", "too_old") and {"loss", "burst", "partition"} <= set(CAUSES)
    part = [{"groups": [[1], [2, 3]], "start_s": 1.0, "end_s": 2.0}]
    lk = link(src=1, dst=2, loss=0.3, partitions=part)
    plain_loss = link(src=1, dst=2, loss=0.3)
    seen = dict.fromkeys(CAUSES, 0)
    for seq in range(400):
        cause = lk.lost_cause(seq)
        assert lk.lost(seq) == (cause != KEPT)
        if cause:
            seen[CAUSES[cause - 1]] += 1
        if plain_loss.lost(seq):                  # loss comes first in the package's order
            assert CAUSES[cause - 1] == "loss"
        elif 1.0 <= seq * 0.05 < 2.0:
            assert CAUSES[cause - 1] == "partition"
        else:
            assert cause == KEPT
    assert seen["loss"] > 80 and 0 < seen["partition"] < 20 and seen["channel"] == seen["too_old"] == 0


def test_delay_rounds_up_to_whole_ticks_and_fifo_never_reorders():
    lk = link(delay_ms=120.0)                               # 2.4 ticks -> 3
    assert [lk.usable_from(k) for k in range(4)] == [4, 5, 6, 7]
    fifo = link(jitter_ms=300.0)
    usable = [fifo.usable_from(k) for k in range(2000)]
    assert all(b >= a for a, b in zip(usable, usable[1:], strict=False))
    re = link(jitter_ms=300.0, reorder=True)
    usable_re = [re.usable_from(k) for k in range(2000)]
    inversions = sum(1 for a, b in zip(usable_re, usable_re[1:], strict=False) if b < a)
    assert inversions > 100
    assert usable_re == [link(jitter_ms=300.0, reorder=True).usable_from(k) for k in range(2000)]


def test_duplicates_and_noise_are_seeded():
    a, b, c = link(duplicate=0.1), link(duplicate=0.1), link(seed=8, duplicate=0.1)
    dups = [a.duplicated(k) for k in range(N)]
    assert dups == [b.duplicated(k) for k in range(N)] != [c.duplicated(k) for k in range(N)]
    assert sum(dups) / N == pytest.approx(0.1, abs=0.01)
    n = link(noise_position_m=0.1, noise_heading_rad=0.02)
    xs = [n.noise(k)[0] for k in range(N)]
    assert sum(xs) / N == pytest.approx(0.0, abs=0.005)
    assert math.sqrt(sum(x * x for x in xs) / N) == pytest.approx(0.1, rel=0.03)


def test_expected_tick_skips_lost_and_late_poses():
    lk = link(loss=0.3, delay_ms=100.0)                     # 2 ticks
    for tick in range(5, 300):
        e = lk.expected_tick(tick)
        assert e <= tick - 3 and not lk.lost(e) and lk.usable_from(e) <= tick
        assert all(lk.lost(s) or lk.usable_from(s) > tick for s in range(e + 1, tick))


def test_percentile():
    assert percentile([], 50) is None
    assert percentile([1.0, 2.0, 3.0, 4.0], 50) == 2.5
    assert percentile(list(range(101)), 99) == 99


def test_long_link_keeps_bounded_history_with_the_same_decisions(monkeypatch):
    """A link's sequential state (FIFO floor, Gilbert-Elliott chain, loss decisions) keeps
    only its newest ticks, so a long run's robots stay flat; decided in order, as a robot
    asks (each pose as it arrives, then the pose it must hold for the tick), the answers
    equal those of a link that forgets nothing."""
    from zswarm.protocol.links import burst, draws
    kw = dict(loss=0.1, delay_ms=60.0, jitter_ms=80.0, ge_p=0.05, ge_r=0.3, ge_loss_bad=0.8)

    def walk(history, ticks):
        monkeypatch.setattr(draws, "HISTORY_TICKS", history)
        monkeypatch.setattr(Link, "LOST_CACHE", 2 * history)
        lk = link(**kw)
        out = []
        for tick in range(ticks):
            seq = tick - 1
            if seq >= 0:
                out.append((lk.lost(seq), lk.usable_from(seq), burst.bad_state(lk, seq)))
            out.append(lk.expected_tick(tick))
        return out, lk

    ticks = 3000
    short, lk = walk(64, ticks)
    whole, _ = walk(10 * ticks, ticks)
    assert short == whole
    assert len(lk._usable.items) < 128 and len(lk.state["burst"].items) < 128 and len(lk._lost) <= 128
    assert lk._usable.start > ticks - 200          # it did forget


EVERY = '''"""every: lose each pose whose tick is k - 1 modulo k (a fault added as one file)."""
from zswarm.protocol.schema import F, non_negative

KEYS = (("drop_every", F("int", 0, non_negative)),)
MEANINGS = {"drop_every": "lose each pose whose tick is k - 1 modulo k (0: off)"}


def active(link):
    return link.params.drop_every > 0


def loses(link, seq):
    return seq % link.params.drop_every == link.params.drop_every - 1
'''


def test_every_module_of_the_links_package_is_one_kind():
    """Link models and faults share one package (zswarm.protocol.links) and are told apart
    by what they declare: each module is a model (a channel) or a fault (link keys, a
    decision) or one of the named engines, never two kinds, never none; every fault that
    loses poses has its ledger cause in CAUSES, and every model its causes declared."""
    import os
    import pkgutil
    from types import SimpleNamespace

    from zswarm.protocol import links
    from zswarm.protocol.links import faults, models
    names = {m.name for m in pkgutil.iter_modules([links.HERE])
             if os.path.exists(os.path.join(links.HERE, f"{m.name}.py"))}    # sources, not mypyc's
    model_names = {links.name_of(m) for m in links.found("model", ())}
    fault_names = {links.name_of(m) for m in faults.FAULTS}
    assert model_names == set(models.MODELS[1:]) == {"radio", "ns3"}
    assert fault_names == {"delay", "loss", "burst", "duplicate", "noise", "partition"}
    assert names == model_names | fault_names | set(links.ENGINES)
    assert not model_names & fault_names
    for m in faults.FAULTS:
        assert callable(m.active) and isinstance(m.MEANINGS, dict)
        assert {k for k, _ in m.KEYS} <= set(m.MEANINGS)
        if hasattr(m, "loses"):
            assert faults.cause_of(m) in CAUSES
    for name in models.MODELS[1:]:
        m = models.module(name)
        assert models.causes(name) and set(m.MEANINGS) >= set(dict(m.KEYS))
    # the rule itself: a channel makes a model even beside keys and a decision
    assert links.is_model(SimpleNamespace(channel=len, KEYS=(), loses=len))
    assert not links.is_fault(SimpleNamespace(channel=len, KEYS=(), loses=len))
    assert links.is_fault(SimpleNamespace(KEYS=(), noise=len))
    assert not links.is_fault(SimpleNamespace(KEYS=()))       # keys but no decision: neither


def test_a_new_fault_is_one_file_in_the_links_package(tmp_path):
    """zswarm laid out as installed, its protocol part copied: one file added to
    protocol/links. `zswarm keys` gives its key on every link and per link, a bad value
    is refused in one line, and a run of real processes loses exactly its poses (each
    link's sent and dropped in the summary), a per-link override included. Its drops are
    put down to it by name (its module name: it declares no CAUSE) and a partition's to the
    partition, which comes first in the package's order: the summary's ``dropped_by`` and
    links.csv's ``drop_fault_<cause>`` columns count exactly those."""
    import csv
    import os
    import subprocess
    import sys

    from tests.conftest import SCENARIOS, load_summary, package_copy
    env = package_copy(tmp_path, ("protocol",), {"protocol/links/every.py": EVERY})
    cli = [sys.executable, "-m", "zswarm.cli"]
    keys = subprocess.run([*cli, "keys"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert keys.returncode == 0
    assert "network.drop_every" in keys.stdout and "network.links.N.drop_every" in keys.stdout
    paper = os.path.join(SCENARIOS, "paper_potential.toml")
    bad = subprocess.run([*cli, "check", paper, "--set", "network.drop_every=-1"], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "network.drop_every" in bad.stderr and "Traceback" not in bad.stderr
    out = str(tmp_path / "run")
    done = subprocess.run([*cli, "run", paper, "--out", out, "--set", "max_time_s=3",
                           "--set", "network.drop_every=4",
                           "--set", "network.links=[{from=2, to=1, drop_every=3}]",
                           "--set", "network.partitions=[{groups=[[1],[2,3]],start_s=1.0,end_s=2.0}]",
                           "--no-figures", "--no-mcap", "--no-replay", "--quiet"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    links = load_summary(out)["links"]
    assert len(links) == 6
    with open(os.path.join(out, "links.csv"), newline="") as fh:
        rows = {f"{r['from']}->{r['to']}": r for r in csv.DictReader(fh)}
    for name, link in links.items():
        k = 3 if name == "2->1" else 4
        src, dst = (int(x) for x in name.split("->"))
        cross = (src == 1) != (dst == 1)
        cut = {t for t in range(link["sent"]) if cross and 1.0 <= t * 0.05 < 2.0}
        lost = sum(1 for t in range(link["sent"]) if t % k == k - 1 and t not in cut)
        assert link["sent"] >= 59 and link["dropped"] == lost + len(cut), (name, link)
        assert link["dropped_by"] == {c: {"every": lost, "partition": len(cut)}.get(c, 0)
                                      for c in CAUSES + ("every",)}, (name, link)
        assert int(rows[name]["drop_fault_every"]) == lost
        assert int(rows[name]["drop_fault_partition"]) == len(cut)
        assert int(rows[name]["drop_fault"]) == lost + len(cut)
    assert sum(v["dropped_by"]["partition"] for v in links.values()) == 4 * 20
