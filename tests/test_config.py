"""The scenario's typed records: every record names exactly its table's keys, a robot's
slice holds only what is its own, and the records cannot be changed."""
import dataclasses

import pytest

from zswarm.protocol import config, formation
from zswarm.protocol import scenario as scn
from zswarm.protocol.config import Arrival, Gains, Limits, Runtime

SWARM = "scenarios/swarm_10.toml"
LF = "scenarios/paper_leader_follower.toml"


@pytest.mark.parametrize("cls,table", [(Gains, "gains"), (Limits, "robot"), (Arrival, "arrival"),
                                       (Runtime, "runtime")])
def test_each_record_names_exactly_the_keys_of_its_table(cls, table):
    assert [f.name for f in dataclasses.fields(cls)] == list(scn.SCHEMA[table].sub)


def test_link_faults_name_the_network_keys_a_link_may_override():
    link_keys = set(scn.SCHEMA["network"].sub["links"].sub) - {"from", "to"}
    assert set(config.LINK_KEYS) == link_keys
    assert set(config.LINK_KEYS) <= set(scn.SCHEMA["network"].sub)


def test_a_robot_gets_its_own_links_and_neighbours_only():
    sc = scn.load(SWARM, ["network.loss=0.1", "network.links=[{from=2, to=1, loss=0.5, delay_ms=40}]"])
    cfg = config.robot_config(sc, 1)
    assert cfg.robot_id == 1 and 1 not in cfg.watch and 2 in cfg.watch
    assert set(cfg.link_faults) == set(cfg.watch) == set(cfg.starts)
    assert cfg.link_faults[2].loss == 0.5 and cfg.link_faults[2].delay_ms == 40.0
    others = [j for j in cfg.watch if j != 2]
    assert others and all(cfg.link_faults[j].loss == 0.1 and cfg.link_faults[j].delay_ms == 0.0
                          for j in others)
    assert cfg.starts[2].tick == -1 and cfg.starts[2].x_m == scn.start_of(sc, 2)["start_m"][0]
    assert cfg.gains.k1 == sc["gains"]["k1"] and cfg.limits.radius_m == sc["robot"]["radius_m"]
    assert cfg.fingerprint == scn.fingerprint(sc) + "/" + formation.slots_digest(sc)
    assert config.robot_config(sc, 2).link_faults[1].loss == 0.1      # 2 -> 1 only
    with pytest.raises(AttributeError, match="no link fault key 'los'"):
        _ = cfg.link_faults[2].los
    # the world's slice of the same scenario: [[network.links]] is no channel's table
    # (the world of such a run failed on it before the faults became modules)
    assert dict(config.world_config(sc).channel_table) == {}


def test_records_are_frozen_and_built_by_keyword():
    cfg = config.robot_config(scn.load(LF), 2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.gains.k1 = 9.0
    with pytest.raises(TypeError):
        cfg.params["x"] = 1
    with pytest.raises(TypeError):
        Gains(*[1.0] * len(dataclasses.fields(Gains)))


def test_a_robot_of_another_scenario_is_refused_in_one_line():
    with pytest.raises(scn.ScenarioError, match="no robot has id 99"):
        config.robot_config(scn.load(LF), 99)


def test_with_defaults_fills_the_schema_defaults():
    g = config.with_defaults(Gains, pair_k=2.5)
    assert g.pair_k == 2.5 and g.k2 == scn.SCHEMA["gains"].sub["k2"].default
    assert config.with_defaults(Limits).radius_m == scn.SCHEMA["robot"].sub["radius_m"].default


def test_the_world_slice_carries_its_starts_in_robot_order():
    sc = scn.load(LF)
    w = config.world_config(sc)
    assert w.robot_ids == tuple(scn.robot_ids(sc))
    assert w.starts[0] == (sc["robots"][0]["start_m"][0], sc["robots"][0]["start_m"][1],
                           sc["robots"][0]["heading_rad"])
    assert w.leader_follower and w.arrival.speed_tolerance_mps == sc["arrival"]["speed_tolerance_mps"]
