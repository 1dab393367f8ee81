"""A delay longer than the poses a robot holds: the pose a lockstep robot waits for must
still be in its inbox (found by `zswarm margin`: at 4 s of delay every robot waited for
ever at tick 81 and the run failed)."""
from conftest import SCENARIOS

from zswarm.agents.core import AgentCore
from zswarm.protocol import scenario as scn
from zswarm.protocol.config import robot_config
from zswarm.protocol.kinematics import Kin
from zswarm.protocol.messages import Pose


def test_a_robot_holds_the_poses_its_delay_holds_back():
    sc = scn.load(f"{SCENARIOS}/paper_potential.toml", ["network.delay_ms=4000"])   # 80 ticks
    core = AgentCore(robot_config(sc, 1))
    for tick in range(0, 120):
        for j in core.watch:
            core.receive(Pose(robot_id=j, t_s=tick * 0.05, stamp_ns=0, kin=Kin(
                x_m=float(j), y_m=0.0, theta_rad=0.0, v_mps=0.0, omega_radps=0.0, tick=tick)))
        if tick >= 1:
            assert core.missing(tick + 1) == [], tick + 1     # every pose it needs is in hand
    assert all(core.known[j].tick == 120 - 1 - 80 for j in core.watch)
