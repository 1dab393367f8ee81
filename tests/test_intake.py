"""The world's intake is a part with its own state: built from the parts it reads (no world
shell, no Zenoh session), it files a command that passes with the clock's ``take``, and
refuses, counts and loses by its own rules. A pure test of its main-thread half; its
Zenoh half runs in every swarm test (tests/test_misbehaving.py, tests/test_bad_host.py)."""
import os

from tests.conftest import SCENARIOS
from zswarm.protocol import scenario as scn
from zswarm.protocol.config import world_config
from zswarm.protocol.keys import Keys
from zswarm.protocol.messages import Command
from zswarm.world.core import WorldCore
from zswarm.world.events import EventLog
from zswarm.world.intake import Alive, Bad, Intake, LostCause
from zswarm.world.meter import Meter
from zswarm.world.pauses import Pauses
from zswarm.world.reports import ReportsByTick


def intake(closed: bool) -> tuple[Intake, list]:
    config = world_config(scn.load(os.path.join(SCENARIOS, "paper_potential.toml")))
    core = WorldCore(config)
    taken: list = []
    part = Intake(keys=Keys("t1"), core=core, reports=ReportsByTick(core.ids, realtime=False),
                  meter=Meter(config), pauses=Pauses(), event_log=EventLog(core, None),
                  closed=closed, take=lambda msg, cmds: taken.append(msg.robot_id))
    return part, taken


def command(part: Intake, rid: int, fp: str | None = None) -> Command:
    return Command(robot_id=rid, tick=0, alpha_mps2=0.0, beta_radps2=0.0,
                   scenario_fp=part.core.fingerprint if fp is None else fp)


def test_a_command_that_passes_goes_to_the_clock_and_one_of_no_robot_is_refused():
    part, taken = intake(closed=True)
    for item in (Alive(robot_id=1, up=True), command(part, 1), command(part, 9)):
        part.handle(item, {})
    assert taken == [1] and part.alive == {1}
    assert part.rejected == {part.keys.cmd(9): 1}
    (ev,) = [e for e in part.event_log.events if e["kind"] == "rejected"]
    assert "no robot 9 in this run" in ev["text"]


def test_a_closed_runs_robot_past_the_bound_is_lost_and_its_commands_refused():
    part, taken = intake(closed=True)
    for _ in range(Intake.REJECTED_LOST_AFTER - 1):
        part.handle(Bad(key=part.keys.report(2), why="tick 7 twice", robot=2), None)
    assert 2 not in part.lost
    part.handle(Bad(key=part.keys.report(2), why="tick 8 twice", robot=2), None)
    assert part.lost[2].cause is LostCause.BROKE_BOUNDS
    assert part.lost[2].reason.startswith("100 of the messages on its keys broke the world's bounds")
    assert 2 not in part.core.live
    part.handle(command(part, 2), {})
    assert taken == [] and part.rejected[part.keys.cmd(2)] == 1
    assert part.rejected_by_robot[2] == {"tick N twice": 100, "command from lost robot N": 1}
    assert [e["robots"] for e in part.event_log.events if e["kind"] == "robot-lost"] == [[2]]


def test_an_open_run_only_counts_and_another_scenario_loses_only_in_a_closed_one():
    for closed in (False, True):
        part, taken = intake(closed=closed)
        for _ in range(Intake.REJECTED_LOST_AFTER + 5):
            part.handle(Bad(key=part.keys.report(3), why="bad", robot=3), None)
        part.handle(command(part, 1, fp="0" * 40), {})
        assert (3 in part.lost) is closed and (1 in part.lost) is closed
        if closed:
            assert part.lost[1].cause is LostCause.OTHER_SCENARIO
        assert taken == [] and part.other_scenario == {1: "0" * 25}
