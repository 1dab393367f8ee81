"""A lost leader, in process: wherever in its route the loss lands, the formation still
arrives (with zswarm's default swirl), and where the paper's gains stall it, the run says
so. The distributed loss is tests/test_robot_loss.py; this sweeps the tick of the loss,
which a kill of a real process cannot place."""
import pytest

from tests.conftest import SCENARIOS
from zswarm.centralized import InProcess
from zswarm.protocol import scenario as scn


def run_losing(sets, victim, at_tick):
    """paper_leader_follower in process, robot ``victim`` lost at ``at_tick``: its world."""
    ref = InProcess(scn.load(f"{SCENARIOS}/paper_leader_follower.toml", sets))
    world = ref.world
    while not world.finished:
        if world.tick == at_tick:
            world.lose(victim)
            ref.agents.pop(victim)
        states = world.states()
        for pose in [ref.agents[s.robot_id].pose_of(s) for s in states]:
            for rid, agent in ref.agents.items():
                if rid != pose.robot_id:
                    agent.receive(pose)
        world.step({s.robot_id: ref.agents[s.robot_id].decide(s) for s in states})
    return world


@pytest.mark.parametrize("at_tick", [380, 420, 440, 446, 452, 458, 500, 560])
def test_a_lost_leader_anywhere_on_the_route_leaves_a_formation_that_arrives(at_tick):
    world = run_losing(["gains.obstacle_swirl=1.0"], 1, at_tick)
    assert world.status == "arrived", world.progress.reason
    m = world.metrics()
    assert m["collisions"] == []
    e3 = m["lphi_error_final"]["3"]
    assert e3["l_error_m"] < 0.1 and e3["phi_error_rad"] < 0.1


def test_the_papers_gains_trapped_behind_the_dead_leader_say_stalled():
    # without swirl, law (11) has a rest point behind the dead leader's disc: robot 3 holds
    # still there, about 12 m from its slot; the run ends as stalled, naming the formation
    world = run_losing([], 1, 446)
    assert world.status == "stalled"
    assert "no progress" in world.progress.reason and "formation error" in world.progress.reason
    assert world.metrics()["formation_error_final_m"] > 10
