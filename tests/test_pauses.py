"""The parts that keep a stopped world: the world's own stop detector and its away robots
(zswarm.world.pauses), the robot's view of its world (zswarm.agents.world_watch), and the
endpoint check that tells a dead world from a stopped one. Pure parts, tested directly;
the end-to-end stops are in tests/test_bad_host.py."""
import socket
import threading
import time

from zswarm.agents.world_watch import WorldWatch
from zswarm.protocol.session import free_tcp_endpoint, refuses
from zswarm.world.pauses import Pauses


def test_a_beat_late_by_more_than_the_wait_it_asked_for_is_a_stop_and_is_recorded():
    p = Pauses()
    p.start()
    time.sleep(0.05)
    assert p.beat_after(0.05, tick=3, t_s=0.15) == 0.0     # it waited as it asked
    p.beat = time.monotonic() - 3.0                          # the process was stopped 3 s
    gap = p.beat_after(0.0, tick=4, t_s=0.2)
    assert 2.9 < gap < 3.2
    (stop,) = p.stops
    assert stop.tick == 4 and stop.as_dict()["stopped_s"] == round(gap, 3)
    assert p.stopped_s == gap


def test_before_the_start_a_late_beat_is_no_stop():
    p = Pauses()
    p.beat = time.monotonic() - 3.0
    assert p.beat_after(0.0, tick=0, t_s=0.0) == 0.0 and p.stops == []


def test_a_token_that_goes_soon_after_a_resume_is_away_until_it_comes_back_or_overdue(monkeypatch):
    p = Pauses()
    p.start()
    assert not p.went(1)                     # no stop yet: a token that goes is a loss
    p.beat = time.monotonic() - 2.0
    assert p.beat_after(0.0, tick=10, t_s=0.5) > 0
    assert p.went(1) and p.went(2)
    assert p.back(1, 10) and not p.back(1, 10)    # back once
    assert p.overdue() == []
    p.away[2] = time.monotonic() - 0.01      # robot 2's time to come back has passed
    assert p.overdue() == [2] and p.away == {}
    p.resumed_at = time.monotonic() - Pauses.REJOIN_S - 0.1
    assert not p.went(3)                     # long after the resume: a loss again


def _listening():
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    return srv, f"tcp/127.0.0.1:{srv.getsockname()[1]}"


def test_an_endpoint_refuses_only_when_nothing_listens():
    srv, ep = _listening()
    try:
        assert not refuses(ep)
    finally:
        srv.close()
    assert refuses(ep)
    assert refuses(free_tcp_endpoint())
    assert not refuses("udp/127.0.0.1:1")           # not a stream endpoint: never said gone


def _watch(endpoints, hold_s=5.0):
    gone = threading.Event()
    w = WorldWatch(endpoints, hold_s, gone.set)
    w.POLL_S = 0.02
    w.token(True)
    return w, gone


def test_a_world_whose_endpoint_refuses_is_gone_at_once():
    w, gone = _watch([free_tcp_endpoint()])
    w.token(False)
    assert gone.wait(1.0) and w.gone


def test_a_world_whose_endpoint_still_listens_is_away_and_kept_when_its_token_comes_back():
    srv, ep = _listening()
    try:
        w, gone = _watch([ep])
        w.token(False)
        assert w.away and not gone.wait(0.3)
        w.token(True)
        assert not w.away and not gone.wait(0.2) and w.away_times == 1
    finally:
        srv.close()


def test_an_away_world_is_gone_after_the_hold():
    srv, ep = _listening()
    try:
        w, gone = _watch([ep], hold_s=0.3)
        t0 = time.monotonic()
        w.token(False)
        assert gone.wait(2.0)
        assert 0.3 <= time.monotonic() - t0 < 1.5
    finally:
        srv.close()


def test_after_the_final_state_the_token_going_ends_the_robot_at_once():
    srv, ep = _listening()
    try:
        w, gone = _watch([ep])
        w.finished = True
        w.token(False)
        assert gone.is_set() and not w.away
    finally:
        srv.close()


def test_a_token_that_goes_before_the_world_was_seen_is_nothing():
    gone = threading.Event()
    w = WorldWatch([free_tcp_endpoint()], 5.0, gone.set)
    w.token(False)
    assert not gone.wait(0.1) and not w.away


def test_a_robot_back_after_a_stop_is_sent_its_state_again_until_a_later_tick_is_answered():
    p = Pauses()
    p.start()
    p.beat = time.monotonic() - 2.0
    p.beat_after(0.0, tick=7, t_s=0.35)
    assert p.went(1) and p.went(2) and p.went(3)
    assert p.back(1, 7) and p.back(2, 7) and p.back(3, 7)
    # tick 7: robot 2's command is in, 1 and 3 are sent theirs at once; not again at once
    assert p.send_again(7, answered={2}, lost=set()) == [1, 3]
    assert p.send_again(7, answered={2}, lost=set()) == []
    p.rejoined[1] = (7, 7, time.monotonic() - 0.01)    # RESEND_S passed for robot 1
    assert p.send_again(7, answered={2}, lost={3}) == [1]
    assert 3 not in p.rejoined                          # lost meanwhile: forgotten
    # tick 8: its state went as usual, so nobody is sent it again before RESEND_S
    assert p.send_again(8, answered=set(), lost=set()) == []
    # a command of tick 8 (later than the return) ends robot 2's watch, not robot 1's
    assert p.send_again(8, answered={2}, lost=set()) == [] and set(p.rejoined) == {1}


def test_the_paused_event_says_the_limit_it_stayed_within_or_crossed():
    p = Pauses()
    assert "within the robots' hold on the world (runtime.world_lease_ms = 40 s)" in p.said(15.0, 40000)
    assert "longer than the robots' hold on the world (runtime.world_lease_ms = 4 s)" in p.said(6.0, 4000)


def test_a_report_put_again_after_a_stop_is_taken_once_and_not_rejected():
    """A robot answers a state sent again with its report too; the world's report path
    takes the repeat as a repeat (not a report of rows it has), and a new report still
    counts."""
    import numpy as np

    from zswarm.protocol.messages import DIAG_COLUMNS, Report
    from zswarm.world.reports import ReportsByTick

    def report(tick, rows):
        ticks = np.arange(tick - rows + 1, tick + 1, dtype="<i8")
        return Report(robot_id=1, tick=tick, diag_ticks=ticks.tobytes(),
                      diag=np.ones((rows, len(DIAG_COLUMNS)), dtype="<f8").tobytes())
    book = ReportsByTick([1, 2], realtime=False)
    first = report(9, 10)
    assert not book.repeated(first) and book.problem(first, 10) is None
    book.take(first)
    assert book.repeated(first)                       # the same again: a repeat
    assert book.problem(first, 10) is not None        # which problem() alone would refuse
    later = report(19, 10)
    assert not book.repeated(later) and book.problem(later, 20) is None


def test_suspicions_in_reports_are_kept_once_a_pair_and_bounded():
    """A robot catches a neighbour once; a report that repeats a pair (or a robot that
    fills its reports with made-up ones) adds nothing past the first of each pair, and
    nothing past SUSPICIONS_MAX in all."""
    from zswarm.protocol.messages import Report
    from zswarm.world.reports import ReportsByTick
    book = ReportsByTick([1, 2, 3], realtime=False)
    book.take(Report(robot_id=1, tick=5, suspects=(2, 5, 1, 3, 5, 2)))
    assert book.new_suspicions == [(1, 2, 5, 1), (1, 3, 5, 2)]
    book.take(Report(robot_id=1, tick=6, suspects=(2, 6, 1)))
    assert book.new_suspicions == [] and len(book.suspicions) == 2
    book.SUSPICIONS_MAX = 3
    book.take(Report(robot_id=2, tick=6, suspects=(1, 6, 1, 3, 6, 1)))
    assert book.new_suspicions == [(2, 1, 6, 1)] and len(book.suspicions) == 3
