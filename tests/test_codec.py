import math

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zswarm.protocol.keys import KeyError_, Keys
from zswarm.protocol.kinematics import STATE_FIELDS, Kin
from zswarm.protocol.messages import (
    MAX_MESSAGE_BYTES,
    VERSION,
    Command,
    Event,
    Pose,
    ProtocolError,
    Report,
    RobotState,
    Status,
    decode,
    encode,
)

SAMPLES = [
    RobotState(robot_id=2, t_s=0.5, kin=Kin(x_m=1.0, y_m=-2.0, theta_rad=0.3, v_mps=0.4, omega_radps=-0.1,
                                            tick=10)),
    Pose(robot_id=3, t_s=0.55, kin=Kin(x_m=1.5, y_m=2.5, theta_rad=-3.1, v_mps=0.0, omega_radps=0.0, tick=11),
         stamp_ns=123456789),
    Command(robot_id=1, tick=12, alpha_mps2=0.25, beta_radps2=-0.75, scenario_fp="00ff"),
    Event(kind="collision", tick=40, t_s=2.0, robots=(1, 2), obstacle=-1, text="robot-robot: robots 1 and 2"),
    Status(state="running", tick=100, t_s=5.0, distance_to_target_m=12.5, result=""),
    Report(robot_id=2, tick=99, final=True, diag_ticks=np.arange(98, 100, dtype="<i8").tobytes(),
           diag=np.arange(18, dtype="<f8").tobytes(), modes=("potential",), link_from=(1, 3),
           link_sent=(100, 100), link_delivered=(90, 100), link_dropped=(10, 0),
           link_duplicated=(0, 0), link_delay_ms_sum=(0.0, 50.0), link_age_ms_p50=(50.0, 50.0),
           link_age_ms_p99=(100.0, 50.0), link_transit_ms_p50=(0.0, 0.0),
           link_transit_ms_p99=(0.0, 0.0), link_series=np.zeros(8, dtype="<f8").tobytes(),
           rejected_keys=("zswarm/x/pose/9",), rejected_counts=(3,), cpu_s=1.25),
]


def test_report_rows_and_non_finite_columns():
    rep = SAMPLES[-1]
    ticks, rows = rep.diag_rows()
    assert ticks.tolist() == [98, 99] and rows.shape == (2, 9) and rows[1, 0] == 9.0
    assert rep.series_rows().shape == (2, 4)
    b = body(rep)
    b["diag"] = np.array([1.0, float("nan")], dtype="<f8").tobytes()
    with pytest.raises(ProtocolError, match="diag"):
        decode(msgpack.packb(b), Report)
    b["diag"] = b"\x00" * 7                    # not whole float64s
    with pytest.raises(ProtocolError, match="diag"):
        decode(msgpack.packb(b), Report)


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda m: type(m).__name__)
def test_round_trip(msg):
    assert decode(encode(msg), type(msg)) == msg


def body(msg):
    return msgpack.unpackb(encode(msg))


KIN = Kin.__struct_fields__


@pytest.mark.parametrize("field,value", [("x_m", float("nan")), ("x_m", float("inf")),
                                          ("x_m", "1.0"), ("tick", 1.5), ("tick", True),
                                          ("robot_id", None), ("v_mps", [1.0]), ("t_s", "0")])
def test_wrong_values_are_rejected(field, value):
    """A wrong value is refused naming its field, inside the Kin array too (state.kin.x_m)."""
    b = body(SAMPLES[0])
    if field in KIN:
        b["kin"][KIN.index(field)] = value
        field = f"kin.{field}"
    else:
        b[field] = value
    with pytest.raises(ProtocolError, match=f"state.{field}:"):
        decode(msgpack.packb(b), RobotState)


def test_kin_goes_on_the_wire_as_an_array_in_field_order():
    """A pose's Kin is an array in Kin's field order; elements a decoder does not know (a
    later version's) are ignored, a short array is refused naming the field."""
    b = body(SAMPLES[1])
    assert KIN == (*STATE_FIELDS, "tick", "age_s")
    assert b["kin"] == [1.5, 2.5, -3.1, 0.0, 0.0, 11, 0.0] and "x_m" not in b and "tick" not in b
    assert decode(msgpack.packb(b), Pose).kin == SAMPLES[1].kin
    assert decode(encode(SAMPLES[1]), Pose).tick == 11
    b["kin"] = [*b["kin"], 9.5, "later"]
    assert decode(msgpack.packb(b), Pose) == SAMPLES[1]
    b["kin"] = b["kin"][:4]
    with pytest.raises(ProtocolError, match="pose.kin: Expected `array` of at least length 5"):
        decode(msgpack.packb(b), Pose)


def test_unknown_version_missing_field_wrong_kind():
    b = body(SAMPLES[0])
    with pytest.raises(ProtocolError, match="version"):
        decode(msgpack.packb(dict(b, v=VERSION + 1)), RobotState)
    with pytest.raises(ProtocolError, match="version"):
        decode(msgpack.packb(dict(b, v=1)), RobotState)        # version 1 had no kin
    del b["kin"]
    with pytest.raises(ProtocolError, match="missing field 'kin'"):
        decode(msgpack.packb(b), RobotState)
    with pytest.raises(ProtocolError, match="kind"):
        decode(encode(SAMPLES[1]), RobotState)


def test_unknown_fields_are_ignored_for_evolution():
    b = body(SAMPLES[2])
    b["added_in_v1_later"] = [1, 2, 3]
    assert decode(msgpack.packb(b), Command) == SAMPLES[2]


def test_sizes_are_capped():
    with pytest.raises(ProtocolError, match="exceeds"):
        decode(b"\x90" * (MAX_MESSAGE_BYTES + 1), Pose)
    huge = msgpack.packb({"v": VERSION, "k": "event", "kind": "x", "tick": 1, "t_s": 0.0,
                          "robots": list(range(1000))})
    with pytest.raises(ProtocolError):
        decode(huge, Event)


def test_truncations_are_rejected():
    data = encode(SAMPLES[2])
    for n in range(len(data)):
        with pytest.raises(ProtocolError):
            decode(data[:n], Command)


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=600))
def test_random_bytes_raise_only_protocol_error(data):
    for cls in (RobotState, Pose, Command, Report):
        try:
            decode(data, cls)
        except ProtocolError:
            pass


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.sampled_from(["v", "k", "robot_id", "t_s", "kin", "zz"]),
                       st.one_of(st.integers(-2**63, 2**64 - 1), st.floats(), st.text(max_size=5), st.none(),
                                 st.booleans(), st.lists(st.integers(-2**63, 2**64 - 1), max_size=3),
                                 st.lists(st.one_of(st.floats(), st.integers(-2**63, 2**64 - 1)),
                                          min_size=4, max_size=8))))
def test_random_maps_raise_only_protocol_error(d):
    try:
        msg = decode(msgpack.packb(d), RobotState)
    except ProtocolError:
        return
    assert math.isfinite(msg.t_s) and all(math.isfinite(getattr(msg.kin, f)) for f in STATE_FIELDS)


def test_keys_are_built_and_parsed_in_one_place():
    k = Keys("run-1")
    assert k.pose(3) == "zswarm/run-1/pose/3"
    assert k.robot_id_of(k.cmd(12)) == 12
    with pytest.raises(KeyError_):
        k.robot_id_of("zswarm/other/cmd/1")
    with pytest.raises(KeyError_):
        k.robot_id_of("zswarm/run-1/cmd/x")
    with pytest.raises(ValueError):
        Keys("bad/run")


def test_filter_rows_two_per_decided_tick_or_none():
    base = dict(robot_id=2, tick=1, diag_ticks=np.arange(2, dtype="<i8").tobytes(),
                diag=np.zeros(18, dtype="<f8").tobytes())
    ok = decode(encode(Report(**base, filter_rows=np.array([1.0, 0.3, 0.0, 1e300]).tobytes())), Report)
    assert ok.filter_array().tolist() == [[1.0, 0.3], [0.0, 1e300]]
    assert decode(encode(Report(**base)), Report).filter_array().shape == (0, 2)   # filter off
    bad = msgpack.packb({"v": VERSION, "k": "report", "robot_id": 2, "tick": 1,
                         "diag_ticks": base["diag_ticks"], "diag": base["diag"],
                         "filter_rows": np.zeros(3, dtype="<f8").tobytes()})
    with pytest.raises(ProtocolError, match="filter_rows"):
        decode(bad, Report)
    nan = msgpack.packb({"v": VERSION, "k": "report", "robot_id": 2, "tick": 1,
                         "diag_ticks": base["diag_ticks"], "diag": base["diag"],
                         "filter_rows": np.array([0.0, np.nan, 0.0, 1.0]).tobytes()})
    with pytest.raises(ProtocolError, match="filter_rows"):
        decode(nan, Report)


def test_a_non_finite_command_is_refused_where_the_law_makes_it():
    """encode does not decode our own output again: a law's NaN is caught in the robot's
    core, with its law, tick and values named (the world would otherwise reject it)."""
    from conftest import SCENARIOS

    from zswarm.agents.core import AgentCore
    from zswarm.agents.laws import LawError
    from zswarm.protocol import scenario as scn
    from zswarm.protocol.config import robot_config, world_config
    from zswarm.world.core import WorldCore
    sc = scn.load(f"{SCENARIOS}/paper_potential.toml",
                  ['formation.law="tests.laws.explodes:law"', "params.nan=true"])
    world = WorldCore(world_config(sc))
    agent = AgentCore(robot_config(sc, 1))
    for _ in range(5):
        state = world.states()[0]
        assert math.isfinite(agent.decide(state).alpha_mps2)
        world.step({s.robot_id: AgentCore(robot_config(sc, s.robot_id)).decide(s)
                    for s in world.states()})
    with pytest.raises(LawError, match=r"non-finite command \(alpha nan.*at tick 5"):
        agent.decide(world.states()[0])


def test_a_law_sees_the_range_sensors_robots_in_its_observation():
    """``Observation.near`` holds every other robot the world's range sensor sees at the
    tick, as a Kin with its sensed motion (the state's near lists, by id);
    the setup no longer carries them."""
    import dataclasses

    from conftest import SCENARIOS

    from zswarm.agents.core import AgentCore
    from zswarm.agents.laws import Kin, Setup
    from zswarm.protocol import scenario as scn
    from zswarm.protocol.config import robot_config, world_config
    from zswarm.world.core import WorldCore
    sc = scn.load(f"{SCENARIOS}/swarm_10.toml", ['formation.law="tests.laws.sees:law"'])
    world = WorldCore(world_config(sc))
    agents = {rid: AgentCore(robot_config(sc, rid)) for rid in world.ids}
    sensed = 0
    for _ in range(3):
        states = world.states()
        world.step({s.robot_id: agents[s.robot_id].decide(s) for s in states})
        for s in states:
            obs = agents[s.robot_id].memory["seen"][-1]
            want = {j: Kin(x_m=s.near_xy_m[2 * k], y_m=s.near_xy_m[2 * k + 1],
                           theta_rad=s.near_motion[3 * k], v_mps=s.near_motion[3 * k + 1],
                           omega_radps=s.near_motion[3 * k + 2], tick=s.tick)
                    for k, j in enumerate(s.near) if j != s.robot_id}
            assert obs.near == want and obs.tick == s.tick
            sensed += len(want)
    assert sensed > 30
    assert "near" not in {f.name for f in dataclasses.fields(Setup)}


def test_one_kin_from_the_world_through_the_wire_to_a_neighbours_law():
    """The Kin a law reads of a neighbour is the one the world put in that neighbour's
    state: the state and the pose carry it through their bytes bit for bit, the inbox keeps
    the decoded pose itself (no copy), and the law sees it dead-reckoned by the pose's age
    (one tick); its own Kin is its decoded state's."""
    from conftest import SCENARIOS

    from zswarm.agents.core import AgentCore
    from zswarm.agents.laws import dead_reckon
    from zswarm.protocol import scenario as scn
    from zswarm.protocol.config import robot_config, world_config
    from zswarm.world.core import WorldCore
    sc = scn.load(f"{SCENARIOS}/swarm_10.toml", ['formation.law="tests.laws.sees:law"'])
    world = WorldCore(world_config(sc))
    agents = {rid: AgentCore(robot_config(sc, rid)) for rid in world.ids}
    before: dict[int, Pose] = {}
    seen = 0
    for _ in range(4):
        sent = world.states()
        states = [decode(encode(s), RobotState) for s in sent]
        assert [s.kin for s in states] == [s.kin for s in sent]
        poses = {s.robot_id: decode(encode(agents[s.robot_id].pose_of(s)), Pose) for s in states}
        assert all(poses[s.robot_id].kin == s.kin and poses[s.robot_id].tick == s.tick for s in states)
        cmds = {}
        for s in states:
            agent = agents[s.robot_id]
            cmds[s.robot_id] = agent.decide(s)
            obs = agent.memory["seen"][-1]
            assert obs.own is s.kin
            if before:
                assert obs.neighbours and all(
                    k == dead_reckon(before[j].kin, sc["dt_s"]) for j, k in obs.neighbours.items())
                seen += len(obs.neighbours)
        for s in states:
            agent = agents[s.robot_id]
            for j in agent.watch:
                assert agent.receive(poses[j])
                assert agent.inbox[j][poses[j].tick] is poses[j]      # the pose as it came
                assert list(agent.usable_at[j]) == list(agent.inbox[j])
        before = poses
        world.step(cmds)
    assert seen >= 3 * len(agents)


@pytest.mark.parametrize("reorder", [False, True])
def test_the_inbox_holds_each_pose_as_it_came_with_when_it_is_usable_under_the_same_tick(reorder):
    """Poses offered out of order, each with when it becomes usable: the inbox keeps the
    Pose objects themselves in tick order with their usable ticks under the same keys (after
    every offer, every promotion and past its bound); what is used is the newest pose usable
    by then (on a FIFO link: the newest of the usable ones before the first one not yet
    usable), and every pose up to it goes."""
    from conftest import SCENARIOS

    from zswarm.agents.core import INBOX_POSES, AgentCore
    from zswarm.protocol import scenario as scn
    from zswarm.protocol.config import robot_config
    sc = scn.load(f"{SCENARIOS}/paper_potential.toml",
                  ["network.jitter_ms=300", f"network.reorder={'true' if reorder else 'false'}"])
    agent = AgentCore(robot_config(sc, 1))
    j = agent.watch[0]
    start = agent.known[j]

    def pose(tick: int) -> Pose:
        return Pose(robot_id=j, t_s=tick * 0.05, kin=Kin(x_m=start.x_m + tick, y_m=start.y_m,
                    theta_rad=0.0, v_mps=0.0, omega_radps=0.0, tick=tick))

    def in_step() -> None:
        assert list(agent.usable_at[j]) == list(agent.inbox[j]) == sorted(agent.inbox[j])

    sent = {t: pose(t) for t in (5, 3, 4, 8, 6)}
    usable = {5: 9, 3: 7, 4: 12, 8: 10, 6: 11}          # tick 4's pose is held back longest
    for t, p in sent.items():
        assert agent.offer(p, usable[t])
        in_step()
    assert all(agent.inbox[j][t] is sent[t] for t in sent)
    agent.missing(10)                                    # promotes what is usable by tick 10
    in_step()
    if reorder:      # usable by 10: 3, 5 and 8; the newest is 8, and every pose up to it goes
        assert agent.known[j] is sent[8].kin and list(agent.inbox[j]) == []
    else:            # in tick order 3 (7), 4 (12): 4 holds the rest back
        assert agent.known[j] is sent[3].kin and list(agent.inbox[j]) == [4, 5, 6, 8]
    for t in range(20, 20 + agent.inbox_cap[j] + 5):     # past the bound: the newest stay
        assert agent.offer(pose(t), 10**6)
        in_step()
    assert len(agent.inbox[j]) == agent.inbox_cap[j] >= INBOX_POSES
    assert max(agent.inbox[j]) == 20 + agent.inbox_cap[j] + 4
