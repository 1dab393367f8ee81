"""A lockstep robot missing a neighbour's pose waits on that neighbour's channel: the wait
ends when the pose comes or after ``Lockstep.POSE_WAIT_S`` (the neighbour then counts as
silent: a host withholding its pose takes no one down with it; its liveliness token going
does not end the wait, since who is lost is the world's word); a flood on a neighbour's
key is dropped and counted and never blocks the receiving thread. Real Zenoh sessions on
loopback (a router and two clients), the robot's own shell."""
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
from zswarm.protocol.kinematics import Kin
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
    return encode(Pose(robot_id=j, t_s=0.05 * tick, kin=Kin(x_m=float(j), y_m=0.0, theta_rad=0.0,
                                                          v_mps=0.0, omega_radps=0.0, tick=tick)))


def later(delay_s: float, fn) -> threading.Thread:
    t = threading.Thread(target=lambda: (time.sleep(delay_s), fn()), daemon=True)
    t.start()
    return t


def test_the_wait_ends_when_the_missing_poses_come(swarm):
    shell, keys, peer, _ = swarm
    assert shell.core.missing(1) == [2, 3]
    later(0.3, lambda: (peer.put(keys.pose(2), pose(2, 0)), time.sleep(0.2),
                        peer.put(keys.pose(3), pose(3, 0))))
    t0 = time.monotonic()
    shell.clock.wait_for_poses(1)
    waited = time.monotonic() - t0
    assert shell.core.missing(1) == []
    assert shell.core.known[2].tick == 0 and shell.core.known[3].tick == 0
    assert 0.4 < waited < 3.0, waited


def test_a_neighbour_whose_token_goes_is_still_waited_for(swarm):
    """Who is lost is the world's word (``state.lost``): a neighbour's token also goes while
    its session reopens after the world's stop, and its pose then comes on the new one."""
    shell, keys, peer, tokens = swarm
    peer.put(keys.pose(2), pose(2, 0))
    later(0.2, tokens[3].undeclare)           # robot 3's session closes ...
    later(0.5, lambda: peer.put(keys.pose(3), pose(3, 0)))    # ... and its pose still comes
    t0 = time.monotonic()
    shell.clock.wait_for_poses(1)
    assert 0.4 < time.monotonic() - t0 < shell.clock.POSE_WAIT_S
    assert shell.core.silent == set() and shell.core.missing(1) == []
    assert shell.core.known[3].tick == 0


def test_a_neighbour_whose_token_comes_back_is_put_the_last_two_poses_again(swarm):
    """Robot 3's token goes and comes back (its session reopened): robot 1 puts its last two
    poses again, since what it put while robot 3 was away did not reach it."""
    shell, keys, peer, tokens = swarm
    got = []
    sub = peer.declare_subscriber(keys.pose(1), lambda s: got.append(s.payload.to_bytes()))
    pub = peer.declare_publisher(keys.pose(1))            # any publisher on robot 1's key
    shell.clock.last_poses = ((pub, pose(1, 4)), (pub, pose(1, 5)))
    tokens[3].undeclare()
    time.sleep(0.3)
    assert got == []                          # gone: nothing put for it yet
    tokens[3] = peer.liveliness().declare_token(keys.alive_robot(3))
    deadline = time.monotonic() + 3.0
    while len(got) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert got == [pose(1, 4), pose(1, 5)]
    sub.undeclare()


def test_a_withheld_pose_is_waited_for_once_then_the_neighbour_is_silent(swarm):
    shell, keys, peer, _ = swarm
    peer.put(keys.pose(2), pose(2, 0))               # robot 3 withholds its pose
    t0 = time.monotonic()
    shell.clock.wait_for_poses(1)
    waited = time.monotonic() - t0
    wait_s = shell.clock.POSE_WAIT_S
    assert wait_s <= waited < wait_s + 1.0, waited
    assert shell.core.silent == {3} and shell.core.missing(1) == []
    peer.put(keys.pose(2), pose(2, 1))
    time.sleep(0.2)
    shell.clock.drain_poses()
    t0 = time.monotonic()
    shell.clock.wait_for_poses(2)                     # the next tick does not wait for it
    assert time.monotonic() - t0 < 0.2
    peer.put(keys.pose(3), pose(3, 2))                # it speaks again: waited for again
    time.sleep(0.2)
    shell.clock.drain_poses()
    assert shell.core.silent == set() and 3 not in shell.core.missing(3)
    assert shell.core.known[3].tick == 2


def test_a_pose_flood_is_dropped_and_counted_and_the_state_still_comes(swarm):
    shell, keys, peer, _ = swarm
    for _ in range(1000):                             # robot 3 floods its key
        peer.put(keys.pose(3), pose(3, 0))
    peer.put(keys.state(1), b"not a state")           # what comes after the flood still comes
    deadline = time.monotonic() + 3.0
    got = None
    while got is None and time.monotonic() < deadline:
        got = shell.clock.state_sub.try_recv()
        time.sleep(0.01)
    assert got is not None and got.payload.to_bytes() == b"not a state"
    time.sleep(0.3)
    shell.clock.drain_poses()
    most = shell.clock.POSES_PER_TICK
    counted = shell.rejected[f"{keys.pose(3)} (flood)"]
    assert 256 - most - 10 <= counted <= 256 - most       # the ring holds 256: the rest overwrote
    assert shell.core.missing(1) == [2] and shell.core.known[3].tick == 0
