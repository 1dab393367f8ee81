"""The scenario as frozen, typed records, parsed once at the boundary.

``zswarm.protocol.scenario`` validates a TOML file into a plain table (defaults filled in, one-line
errors); this module turns that table into records that the processes pass on. Each
process takes only its slice: a robot its ``RobotConfig`` (``robot_config``), the world
its ``WorldConfig`` (``world_config``). On the tick's path code reads attributes of these
records, never string keys of the table.

Field names are the scenario's own keys (``[gains] k1`` is ``Gains.k1``), so a record is
built by keyword from its table, and a test checks that every record names exactly the
keys of its table in the schema. Pure: no I/O.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

from zswarm.protocol.attacks import Attack, attacks_of
from zswarm.protocol.kinematics import Kin
from zswarm.protocol.links.faults import LINK_KEYS

FROZEN = dict(frozen=True, slots=True, kw_only=True)


@dataclass(**FROZEN)
class Gains:
    """``[gains]``: the control laws' gains (docs/scenario-keys.md gives each one's meaning)."""
    pair_k: float
    area_k: float
    k1: float
    k2: float
    k3: float
    target_k: float
    target_soft_m: float
    obstacle_k: float
    obstacle_influence_m: float
    obstacle_swirl: float
    occlusion_m: float
    safety_k: float
    safety_distance_m: float
    force_dead_band: float
    phi_ddot_max_radps2: float
    phi_ddot_tau_s: float
    lphi_a1: float
    lphi_a2: float
    lphi_d_m: float
    lphi_min_speed_mps: float
    lphi_inner_k_v: float
    lphi_inner_k_omega: float
    blend_weight: float
    blend_ramp_m: float


@dataclass(**FROZEN)
class Limits:
    """``[robot]``: every robot's size, actuator limits and range sensor."""
    radius_m: float
    max_speed_mps: float
    max_omega_radps: float
    max_accel_mps2: float
    max_angular_accel_radps2: float
    sensing_radius_m: float


@dataclass(**FROZEN)
class Safety:
    """``[safety]``: the barrier filter on every law's command (zswarm.agents.barrier)."""
    filter: str                     # "barrier" | "off"
    gamma_per_s: float
    margin_m: float
    point_m: float
    brake_share: float
    trust: str                      # "off" | "check" | "resilient" (zswarm.agents.trust)
    trust_f: int                    # under "resilient": the extreme contributions trimmed a side

    @property
    def on(self) -> bool:
        return self.filter == "barrier"


@dataclass(**FROZEN)
class Obstacle:
    """One ``[[obstacles]]`` disc."""
    center_m: tuple[float, float]
    radius_m: float


@dataclass(**FROZEN)
class Arrival:
    """``[arrival]``: when a run counts as arrived."""
    speed_tolerance_mps: float
    formation_tolerance_m: float
    lphi_l_tolerance_m: float
    lphi_phi_tolerance_rad: float
    stall_s: float


@dataclass(**FROZEN)
class Runtime:
    """``[runtime]``: timeouts and reporting rates of the processes."""
    liveness_timeout_s: float
    robot_lease_ms: int
    world_lease_ms: int
    ready_timeout_s: float
    status_every_ticks: int
    flush_every_ticks: int
    trace: bool


@dataclass(frozen=True, kw_only=True)
class LinkFaults:
    """The faults of one directed link (``[network]`` defaults, then ``[[network.links]]``):
    every fault module's keys (zswarm.protocol.links.faults), each read as an attribute
    (``faults.loss``: an instance attribute, read per pose at an attribute's speed), an
    unknown name an AttributeError."""
    values: Mapping[str, Any]

    def __post_init__(self) -> None:
        for name, value in self.values.items():
            object.__setattr__(self, name, value)

    def __getattr__(self, name: str) -> Any:          # only for a name it has not
        if name == "values":             # not yet set (a copy being built)
            raise AttributeError(name)
        try:
            return self.values[name]
        except KeyError:
            raise AttributeError(f"no link fault key {name!r}") from None


@dataclass(**FROZEN)
class Partition:
    """One ``[[network.partitions]]``: links between different groups cut in [start_s, end_s)."""
    groups: tuple[tuple[int, ...], ...]
    start_s: float
    end_s: float

    def side_of(self, robot_id: int) -> int | None:
        for g, members in enumerate(self.groups):
            if robot_id in members:
                return g
        return None


@dataclass(**FROZEN)
class Follower:
    """One ``[[formation.followers]]`` slot: l_m and phi_rad behind ``leader``."""
    id: int
    leader: int
    l_m: float
    phi_rad: float


@dataclass(**FROZEN)
class RobotConfig:
    """One robot's slice of the scenario: what its process needs and nothing of the others'
    settings. ``team`` is the formation's geometry (robots' starts, the formation table,
    lphi_d_m): a robot rebuilds its neighbours and slot from it when robots are lost, never
    on the tick's path."""
    robot_id: int
    fingerprint: str
    dt_s: float
    clock: str                          # "lockstep" | "realtime"
    law: str                            # ours by name, or package.module:function
    gains: Gains
    limits: Limits
    safety: Safety
    target_m: tuple[float, float]
    obstacles: tuple[Obstacle, ...]
    watch: tuple[int, ...]              # whose poses it takes (the law's and the filter's)
    law_watch: tuple[int, ...]          # whose poses its law reads (formation.law_neighbours)
    starts: Mapping[int, Kin]           # the watched robots' scenario starts (tick -1)
    seed: int
    link_faults: Mapping[int, LinkFaults]   # {source robot: faults of source -> this robot}
    partitions: tuple[Partition, ...]
    network_model: str                  # "links" | a channel the world runs (protocol.channels)
    runtime: Runtime
    params: Mapping[str, Any]                     # the scenario's free [params] table, for user laws
    team: Mapping[str, Any]
    attacks: tuple[Attack, ...] = ()    # its own lies (a compromised host: protocol.attacks)

    @property
    def realtime(self) -> bool:
        return self.clock == "realtime"


@dataclass(**FROZEN)
class WorldConfig:
    """The world's slice: the physics, the checks and the run's timing. ``team`` as in
    ``RobotConfig``: the formation's geometry, for its checks and for re-forming."""
    fingerprint: str
    name: str
    dt_s: float
    max_time_s: float
    clock: str
    seed: int
    law: str
    robot_ids: tuple[int, ...]
    starts: tuple[tuple[float, float, float], ...]     # (x_m, y_m, heading_rad) by robot_ids
    limits: Limits
    target_m: tuple[float, float]
    target_tolerance_m: float
    obstacles: tuple[Obstacle, ...]
    arrival: Arrival
    runtime: Runtime
    team: Mapping[str, Any]
    network_model: str
    channel_table: Mapping[str, Any]             # [network.<model>] (empty for "links")
    watched: Mapping[int, tuple[int, ...]]       # {robot: whose poses it takes}
    attacks: tuple[Attack, ...] = ()             # every robot's lies (protocol.attacks)

    @property
    def realtime(self) -> bool:
        return self.clock == "realtime"

    @property
    def leader_follower(self) -> bool:
        from zswarm.protocol import formation
        return formation.leader_follower_law(self.team["formation"])


T = TypeVar("T", bound="DataclassInstance")          # a record type


def record(cls: type[T], table: Mapping[str, Any]) -> T:
    """A record built by keyword from its scenario table (same names)."""
    return cls(**{f.name: table[f.name] for f in fields(cls)})


TABLE_OF = {Gains: "gains", Limits: "robot", Arrival: "arrival", Runtime: "runtime",
            Safety: "safety"}


def with_defaults(cls: type[T], **values: Any) -> T:
    """A record with the scenario's defaults for every field not given (for a law tested
    on its own, or a user's study): ``with_defaults(Gains, pair_k=2.0)``."""
    from zswarm.protocol import scenario as scn
    sub = scn.SCHEMA[TABLE_OF[cls]].sub or {}
    return cls(**{f.name: values.get(f.name, sub[f.name].default) for f in fields(cls)})


def gains_of(sc: Mapping[str, Any]) -> Gains:
    return record(Gains, sc["gains"])


def limits_of(sc: Mapping[str, Any]) -> Limits:
    return record(Limits, sc["robot"])


def obstacles_of(sc: Mapping[str, Any]) -> tuple[Obstacle, ...]:
    return tuple(Obstacle(center_m=(float(o["center_m"][0]), float(o["center_m"][1])),
                          radius_m=o["radius_m"]) for o in sc["obstacles"])


def follower_of(form: Mapping[str, Any], robot_id: int) -> Follower | None:
    for f in form.get("followers", ()):
        if f["id"] == robot_id:
            return record(Follower, f)
    return None


def link_faults(sc: Mapping[str, Any], src: int, dst: int) -> LinkFaults:
    """The faults of link src -> dst: the [network] defaults, then that link's overrides."""
    net = sc["network"]
    values = {k: net[k] for k in LINK_KEYS}
    for link in net["links"]:
        if link["from"] == src and link["to"] == dst:
            values.update({k: v for k, v in link.items() if k in values and v is not None})
    return LinkFaults(values=MappingProxyType(values))


def partitions_of(sc: Mapping[str, Any]) -> tuple[Partition, ...]:
    return tuple(Partition(groups=tuple(tuple(g) for g in p["groups"]), start_s=p["start_s"],
                           end_s=p["end_s"]) for p in sc["network"]["partitions"])


def team_of(sc: Mapping[str, Any]) -> Mapping[str, Any]:
    """The formation's geometry, all zswarm.protocol.formation needs to rebuild a graph."""
    return MappingProxyType({"robots": sc["robots"], "formation": sc["formation"],
                             "gains": {"lphi_d_m": sc["gains"]["lphi_d_m"]},
                             "target": {"position_m": sc["target"]["position_m"]},
                             "safety": {k: sc["safety"][k] for k in ("trust", "trust_f")}})


def run_fingerprint(sc: Mapping[str, Any]) -> str:
    """What every process of a run must agree on: the resolved scenario's fingerprint and,
    after a "/", the digest of the slot map it computed (formation.slots_digest)."""
    from zswarm.protocol import formation
    from zswarm.protocol import scenario as scn
    return f"{scn.fingerprint(sc)}/{formation.slots_digest(sc)}"


def mismatch(mine: str, theirs: str) -> str:
    """Why two run fingerprints differ, in words: another scenario, or the same scenario
    with another slot map (another version of zswarm or of its assignment solver)."""
    if mine.split("/")[0] == theirs.split("/")[0]:
        return (f"the same scenario but another formation slot map (digest {theirs.partition('/')[2]}, "
                f"against {mine.partition('/')[2]}): install the same zswarm and scipy on every host")
    return (f"another scenario (fingerprint {theirs.split('/')[0]}, against {mine.split('/')[0]}): "
            "start every process with the same scenario file, --set and --seed")


def robot_config(sc: Mapping[str, Any], robot_id: int) -> RobotConfig:
    """Robot ``robot_id``'s slice of a validated scenario (ScenarioError: no such robot)."""
    from zswarm.protocol import formation
    from zswarm.protocol import scenario as scn
    scn.start_of(sc, robot_id)
    watch = tuple(formation.watched_by(sc, robot_id))
    starts = {}
    for rid in watch:
        r = scn.start_of(sc, rid)
        starts[rid] = Kin(x_m=r["start_m"][0], y_m=r["start_m"][1], theta_rad=r["heading_rad"],
                          v_mps=0.0, omega_radps=0.0, tick=-1)
    return RobotConfig(
        robot_id=robot_id, fingerprint=run_fingerprint(sc), dt_s=sc["dt_s"], clock=sc["clock"],
        law=sc["formation"]["law"], gains=gains_of(sc), limits=limits_of(sc),
        safety=record(Safety, sc["safety"]),
        target_m=(float(sc["target"]["position_m"][0]), float(sc["target"]["position_m"][1])),
        obstacles=obstacles_of(sc), watch=watch,
        law_watch=tuple(formation.law_neighbours(sc, robot_id)), starts=MappingProxyType(starts),
        seed=sc["seed"],
        link_faults=MappingProxyType({src: link_faults(sc, src, robot_id) for src in watch}),
        partitions=partitions_of(sc), network_model=sc["network"]["model"],
        runtime=record(Runtime, sc["runtime"]),
        params=MappingProxyType(dict(sc.get("params", {}))), team=team_of(sc),
        attacks=attacks_of(sc, robot_id))


def world_config(sc: Mapping[str, Any]) -> WorldConfig:
    from zswarm.protocol import formation
    from zswarm.protocol import scenario as scn
    from zswarm.protocol.links import models
    table = models.table_of(sc["network"]["model"])     # the channel's own table, if any
    return WorldConfig(
        fingerprint=run_fingerprint(sc), name=sc["name"], dt_s=sc["dt_s"],
        max_time_s=sc["max_time_s"], clock=sc["clock"], seed=sc["seed"],
        law=sc["formation"]["law"], robot_ids=tuple(scn.robot_ids(sc)),
        starts=tuple((r["start_m"][0], r["start_m"][1], r["heading_rad"]) for r in sc["robots"]),
        limits=limits_of(sc),
        target_m=(float(sc["target"]["position_m"][0]), float(sc["target"]["position_m"][1])),
        target_tolerance_m=sc["target"]["tolerance_m"], obstacles=obstacles_of(sc),
        arrival=record(Arrival, sc["arrival"]), runtime=record(Runtime, sc["runtime"]),
        team=team_of(sc), network_model=sc["network"]["model"],
        channel_table=MappingProxyType(dict(sc["network"].get(table, {}) if table else {})),
        watched=MappingProxyType({rid: tuple(formation.watched_by(sc, rid))
                                  for rid in scn.robot_ids(sc)}),
        attacks=attacks_of(sc))
