"""The robots' reports: what a robot counts (exact whatever the arrival timing) and how the
world puts reports together tick by tick. Pure functions, tested directly."""
import random

import numpy as np

from zswarm.agents.laws import Decision
from zswarm.agents.report import ReportBook as RobotBook
from zswarm.protocol.messages import Report, decode, encode
from zswarm.protocol.percentiles import percentile, percentile_of_counts
from zswarm.world.progress import FilterBook
from zswarm.world.reports import Released, diag_block, last_active_errors
from zswarm.world.reports import ReportsByTick as WorldBook


def decision(k):
    return Decision(alpha_mps2=0.0, beta_radps2=0.0, force=(k, -k), phi_rad=0.1 * k, e_rad=0.01 * k,
                    active=k % 2 == 0, mode="potential" if k < 5 else "blend", weight=0.5)


def test_percentile_of_counts_equals_the_sorted_list():
    rng = random.Random(3)
    for _ in range(500):
        vals = [rng.choice([0.0, 50.0, 100.0, rng.random()]) for _ in range(rng.randint(1, 40))]
        hist = {}
        for v in vals:
            hist[v] = hist.get(v, 0) + 1
        for q in (0, 50, 99, 100):
            assert percentile_of_counts(hist, q) == percentile(vals, q)
    assert percentile_of_counts({}, 50) is None


def test_counters_at_a_tick_count_only_earlier_poses_whatever_came_first():
    """A neighbour's pose of tick k may arrive before or after this robot decides tick k:
    the report counts it in either case only from tick k + 1 on."""
    early = RobotBook(1, [2], realtime=False, every_ticks=3)
    late = RobotBook(1, [2], realtime=False, every_ticks=3)
    for k in range(3):
        early.received(2, k, delivered=k != 1, duplicated=False)   # pose k before decision k
        early.decided(k, decision(k), [2], [50.0], [0.0])
        late.decided(k, decision(k), [2], [50.0], [0.0])
        late.received(2, k, delivered=k != 1, duplicated=False)    # pose k after it
    a, b = early.report(2), late.report(2)
    assert a == b
    assert (a.link_sent, a.link_delivered, a.link_dropped) == ((2,), (1,), (1,))
    final = late.report(2, final=True)
    assert (final.link_sent, final.link_dropped) == ((3,), (1,))
    assert decode(encode(final), Report) == final


def test_report_rows_modes_and_schedule():
    book = RobotBook(4, [1, 2], realtime=False, every_ticks=5)
    due = []
    for k in range(12):
        book.decided(k, decision(k), [1, 2], [50.0, 100.0 + k], [0.0, 0.0])
        if book.due(k):
            due.append(book.report(k))
    assert [r.tick for r in due] == [4, 9]
    ticks, rows = due[1].diag_rows()
    assert ticks.tolist() == [5, 6, 7, 8, 9]
    assert due[1].modes == ("potential", "blend") and rows[0, 8] == 1.0 and rows[0, 0] == 5.0
    assert due[1].link_age_ms_p50 == (50.0, 104.5)          # ages of ticks 0..9 on link 2
    series = due[0].series_rows()                            # a row per link at tick 0
    assert series[:, 0].tolist() == [0.0, 0.0] and series[:, 1].tolist() == [1.0, 2.0]


def test_world_hands_on_ticks_in_order_once_every_robot_reported():
    robots = {rid: RobotBook(rid, [3 - rid], realtime=False, every_ticks=4) for rid in (1, 2)}
    world = WorldBook([1, 2], realtime=False)
    reports = {1: [], 2: []}
    for k in range(8):
        for rid, book in robots.items():
            book.decided(k, decision(k + rid), [3 - rid], [50.0], [0.0])
            if book.due(k):
                reports[rid].append(book.report(k))
    world.take(reports[2][0])
    assert world.complete_through({1, 2}, stepped=8) == 0      # robot 1 has not reported
    world.take(reports[1][1])                                  # out of order: ticks 4..7
    world.take(reports[1][0])
    assert world.complete_through({1, 2}, stepped=8) == 4
    assert world.complete_through({1}, stepped=6) == 6         # robot 2 lost: not waited for
    rel = world.release(4)
    assert rel.ticks.tolist() == [0, 1, 2, 3] and rel.present.all()
    rows = rel.at(2)
    assert set(rows) == {1, 2} and rows[1][0] == 3.0 and rel.mode_names()[2, 1] == "potential"
    d = diag_block(rel)
    assert d.shape == (4, 2, 8) and d[2, 0, 5] == 1.0 and np.isnan(d[2, 0, 3])   # tick 2 + 1: inactive
    assert d[2, 1, 3] == 0.04                                # robot 2 at tick 2: 2 + 2, active
    assert np.isnan(d[..., 6:]).all()                        # no filter rows: the filter was off
    assert last_active_errors(rel) == [0.04]                 # tick 3: robot 1 (3 + 1) alone
    later = world.release(8)
    assert later.ticks.tolist() == [4, 5, 6, 7] and later.present[:, 0].all()
    assert not later.present[:, 1].any()                     # robot 2's ticks 4..7 never came
    assert set(later.at(0)) == {1}
    assert set(world.links_summary()) == {"2->1", "1->2"}


def test_a_run_directory_is_shown_as_the_user_reads_it(tmp_path, monkeypatch):
    import os

    from zswarm.views.runtext import shown_path
    monkeypatch.chdir(tmp_path)
    assert shown_path(str(tmp_path / "runs" / "paper_potential")) == os.path.join("runs", "paper_potential")
    outside = str(tmp_path.parent / "elsewhere")
    assert shown_path(outside) == outside


def released(rows_by_tick, ids, first=0, modes=None):
    """A Released block from {tick offset: {robot: row}} (rows of DIAG_COLUMNS, and the
    filter's two columns when it ran)."""
    from zswarm.world.reports import ROW_COLUMNS
    n_t = len(rows_by_tick)
    block = np.full((n_t, len(ids), ROW_COLUMNS), np.nan)
    present = np.zeros((n_t, len(ids)), dtype=bool)
    filtered = np.zeros((n_t, len(ids)), dtype=bool)
    for t, rows in rows_by_tick.items():
        for k, rid in enumerate(ids):
            if rid in rows:
                block[t, k, :len(rows[rid])] = rows[rid]
                present[t, k] = True
                filtered[t, k] = len(rows[rid]) == ROW_COLUMNS
    return Released(ids=tuple(ids), ticks=np.arange(first, first + n_t, dtype=np.int64), rows=block,
                    present=present, filtered=filtered,
                    modes=modes or tuple(("potential", "blend") for _ in ids), series={})


def test_the_filter_book_counts_a_block_as_tick_by_tick():
    """Codes 0 (filter on, command kept), 1 (changed), 2 (infeasible: an event each, in tick
    then robot order); robots without the filter's columns are not counted."""
    head = (0.5, -0.25, 1.0, 0.0, 0.1, 1.0, 0.75, 2.5, 0.0)
    rel = released({0: {1: head + (0.0, 3.0), 2: head + (2.0, 0.5), 3: head},
                    1: {1: head + (2.0, 0.25), 2: head + (1.0, 0.75)},
                    2: {2: head + (2.0, 1.5)}}, [1, 2, 3], first=10)
    book = FilterBook([1, 2, 3])
    events = book.observe(rel, 0.05)
    assert [(e["tick"], e["robots"]) for e in events] == [(10, [2]), (11, [1]), (12, [2])]
    assert events[0]["t_s"] == 10 * 0.05
    got = book.summary()
    assert set(got) == {"1", "2"}                     # robot 3 ran no filter
    assert got["1"] == {"active_share": 0.5, "infeasible_ticks": 1, "barrier_min_mps": 0.25}
    assert got["2"] == {"active_share": 1.0, "infeasible_ticks": 2, "barrier_min_mps": 0.5}


def test_mode_names_index_each_robots_own_names():
    head = (0.0,) * 8
    rel = released({0: {1: head + (1.0,), 2: head + (0.0,)}, 1: {1: head + (7.0,)}}, [1, 2],
                   modes=(("potential", "blend"), ("lphi",)))
    names = rel.mode_names()
    assert names[0].tolist() == ["blend", "lphi"] and names[1].tolist() == ["", ""]
