"""A lockstep robot missing a neighbour's pose blocks on that neighbour's channel (no
polling sleep): the wait ends when the pose comes, or when the neighbour's liveliness token
goes. Real Zenoh sessions on loopback (a router and two clients), the robot's own shell."""
import signal
import threading
import time

import pytest
import zenoh
from conftest import SCENARIOS

from zswarm.agents.process import WAKE, AgentShell
from zswarm.protocol import scenario as scn
from zswarm.protocol.config import robot_config
from zswarm.protocol.keys import Keys
from zswarm.protocol.messages import Pose, encode
from zswarm.protocol.session import client_config, free_tcp_endpoint, hub_config


@pytest.fixture
def swarm():
    """A router, robot 1's shell on its own client session, and a peer session that plays
    robots 2 and 3 (their liveliness tokens declared)."""
    ep = free_tcp_endpoint()
    keys = Keys("wait-test")
    shell = AgentShell(robot_config(scn.load(f"{SCENARIOS}/paper_potential.toml"), 1), keys)
    old = {sig: signal.signal(sig, shell.on_signal) for sig in (WAKE,)}
    with zenoh.open(hub_config([ep])) as hub, zenoh.open(client_config([ep])) as mine, \
            zenoh.open(client_config([ep])) as peer:
        tokens = {j: peer.liveliness().declare_token(keys.alive_robot(j)) for j in (2, 3)}
        subs = shell.clock.subscribe(mine)
        subs.append(mine.liveliness().declare_subscriber(keys.alive_all, shell.on_alive,
                                                         history=True))
        time.sleep(0.3)
        shell.pending_tick = 1                 # deciding tick 1: the poses of tick 0 wanted
        yield shell, keys, peer, tokens
        for s in subs:
            s.undeclare()
        assert hub is not None
    for sig, handler in old.items():
        signal.signal(sig, handler)


def pose(j: int, tick: int) -> bytes:
    return encode(Pose(robot_id=j, tick=tick, t_s=0.05 * tick, x_m=float(j), y_m=0.0,
                       theta_rad=0.0, v_mps=0.0, omega_radps=0.0))


def later(delay_s: float, fn) -> threading.Thread:
    t = threading.Thread(target=lambda: (time.sleep(delay_s), fn()), daemon=True)
    t.start()
    return t


def test_the_wait_ends_when_the_missing_poses_come(swarm):
    shell, keys, peer, _ = swarm
    assert shell.core.missing(1, shell.live) == [2, 3]
    later(0.3, lambda: (peer.put(keys.pose(2), pose(2, 0)), time.sleep(0.2),
                        peer.put(keys.pose(3), pose(3, 0))))
    t0 = time.monotonic()
    shell.clock.wait_for_poses(1)
    waited = time.monotonic() - t0
    assert shell.core.missing(1, shell.live) == []
    assert shell.core.known[2].tick == 0 and shell.core.known[3].tick == 0
    assert 0.4 < waited < 3.0, waited


def test_a_neighbour_gone_breaks_the_wait(swarm):
    shell, keys, peer, tokens = swarm
    peer.put(keys.pose(2), pose(2, 0))
    later(0.4, tokens[3].undeclare)           # robot 3 dies without its pose of tick 0
    t0 = time.monotonic()
    shell.clock.wait_for_poses(1)
    assert time.monotonic() - t0 < 3.0
    assert 3 not in shell.live and shell.core.missing(1, shell.live) == []
    assert shell.core.known[2].tick == 0 and shell.core.known[3].tick == -1
