"""Scenario files: TOML, validated on load, with ``--set`` overrides.

Every process of a run reads the same resolved ``scenario.toml``. Validation errors are
``ScenarioError`` with one line that names the key and says what was expected.
"""
from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping, Sequence
from typing import Any

from zswarm.protocol import attacks, formation
from zswarm.protocol.errors import ScenarioError as ScenarioError  # re-exported: scn.ScenarioError
from zswarm.protocol.links import faults, models
from zswarm.protocol.schema import REQUIRED, F, non_negative, non_positive, positive, share, unit_interval  # noqa: F401 (re-exported: the schema's parts)

ROBOT = {
    "id": F("int", REQUIRED, positive),
    "start_m": F("vec2", REQUIRED),
    "heading_rad": F("float", 0.0),
    "offset_m": F("vec2", None),
}
FOLLOWER = {
    "id": F("int", REQUIRED, positive),
    "leader": F("int", REQUIRED, positive),
    "l_m": F("float", REQUIRED, positive),
    "phi_rad": F("float", REQUIRED),
}
SCHEMA = {
    "name": F("str", REQUIRED),
    "description": F("str", ""),
    "dt_s": F("float", REQUIRED, positive),
    "max_time_s": F("float", REQUIRED, positive),
    "seed": F("int", 0),
    "clock": F("enum", "lockstep", choices=("lockstep", "realtime")),
    "target": F("table", REQUIRED, sub={
        "position_m": F("vec2", REQUIRED),
        "tolerance_m": F("float", 0.3, positive),
    }),
    "obstacles": F("tables", [], sub={
        "center_m": F("vec2", REQUIRED),
        "radius_m": F("float", REQUIRED, positive),
    }),
    "robot": F("table", {}, sub={
        "radius_m": F("float", 0.2, positive),
        "max_speed_mps": F("float", 1.5, positive),
        "max_omega_radps": F("float", 3.0, positive),
        "max_accel_mps2": F("float", 2.0, positive),
        "max_angular_accel_radps2": F("float", 6.0, positive),
        # default: the safety filter's first-sight range (protocol.envelope), 2 m without it
        "sensing_radius_m": F("float", None, non_negative),
    }),
    "robots": F("tables", REQUIRED, sub=ROBOT),
    "formation": F("table", REQUIRED, sub={
        "law": F("str", "potential"),
        "shape": F("enum", "polygon", choices=("polygon", "line", "wedge", "grid", "offsets", "lphi")),
        "side_m": F("float", 3.0, positive),
        "columns": F("int", None, positive),
        "neighbours": F("int", 6, non_negative),
        "leader": F("int", None, positive),
        "followers": F("tables", [], sub=FOLLOWER),
        "reflection": F("enum", "forbid", choices=("forbid", "allow")),
        "assign": F("enum", "optimal", choices=("optimal", "ids")),
    }),
    "gains": F("table", {}, sub={
        "pair_k": F("float", 1.0, positive),
        "area_k": F("float", 1.0, non_negative),
        "k1": F("float", 1.0, positive),
        "k2": F("float", 4.0, positive),
        "k3": F("float", 4.0, positive),
        "target_k": F("float", 1.0, non_negative),
        "target_soft_m": F("float", 2.0, positive),
        "obstacle_k": F("float", 4.0, non_negative),
        "obstacle_influence_m": F("float", 1.5, positive),
        "obstacle_swirl": F("float", 1.0, non_negative),
        "occlusion_m": F("float", 1.0, non_negative),
        "safety_k": F("float", 0.0, non_negative),
        "safety_distance_m": F("float", 1.0, positive),
        "force_dead_band": F("float", 0.05, positive),
        "phi_ddot_max_radps2": F("float", 5.0, non_negative),
        "phi_ddot_tau_s": F("float", 0.2, positive),
        "lphi_a1": F("float", 1.0, positive),
        "lphi_a2": F("float", 1.0, positive),
        "lphi_d_m": F("float", 0.3, positive),
        "lphi_min_speed_mps": F("float", 0.0, non_positive),
        "lphi_inner_k_v": F("float", 4.0, positive),
        "lphi_inner_k_omega": F("float", 8.0, positive),
        "blend_weight": F("float", 0.8, unit_interval),
        "blend_ramp_m": F("float", 0.5, positive),
    }),
    "arrival": F("table", {}, sub={
        "speed_tolerance_mps": F("float", 0.02, positive),
        "formation_tolerance_m": F("float", 0.05, positive),
        "lphi_l_tolerance_m": F("float", 0.1, positive),
        "lphi_phi_tolerance_rad": F("float", 0.1, positive),
        "stall_s": F("float", 30.0, non_negative),
    }),
    "safety": F("table", {}, sub={
        "filter": F("enum", "barrier", choices=("barrier", "off")),
        "gamma_per_s": F("float", 2.0, positive),
        "margin_m": F("float", 0.1, non_negative),
        "point_m": F("float", 0.2, positive),
        "brake_share": F("float", 0.5, share),
        "trust": F("enum", "off", choices=("off", "check", "resilient")),
        "trust_f": F("int", 1, non_negative),
    }),
    "network": F("table", {}, sub={
        **models.schema(),
        **faults.schema(),
        "links": F("tables", [], sub={
            "from": F("int", REQUIRED, positive),
            "to": F("int", REQUIRED, positive),
            **faults.link_schema(),
        }),
        "partitions": F("tables", [], sub={
            "groups": F("any", REQUIRED),
            "start_s": F("float", REQUIRED, non_negative),
            "end_s": F("float", REQUIRED, non_negative),
        }),
    }),
    "attacks": attacks.SCHEMA,
    "params": F("any", {}),
    "runtime": F("table", {}, sub={
        "liveness_timeout_s": F("float", 10.0, positive),
        "robot_lease_ms": F("int", 1000, positive),
        "world_lease_ms": F("int", 40000, positive),
        "ready_timeout_s": F("float", 60.0, positive),
        "status_every_ticks": F("int", 20, positive),
        "flush_every_ticks": F("int", 100, positive),
        # timestamps on the tick's path, summed up in summary.json "trace" (zswarm bench --trace)
        "trace": F("bool", False),
    }),
}


def validate(raw: dict[str, Any]) -> dict[str, Any]:
    """A complete scenario (defaults filled in) from a parsed TOML table, or ScenarioError."""
    out = _table(raw, SCHEMA, "")
    _check_semantics(out)
    from zswarm.protocol import safety_checks
    safety_checks.fill_and_check(out)
    return out


def _table(raw: Any, schema: Mapping[str, F], prefix: str) -> dict[str, Any]:
    if not isinstance(raw, dict):
        raise ScenarioError(f"{prefix.rstrip('.') or 'scenario'}: expected a table, got {_show(raw)}")
    for key in raw:
        if key not in schema:
            where = prefix.rstrip(".") or "the top level"
            raise ScenarioError(f"unknown key '{prefix}{key}' in {where} "
                                f"(known: {', '.join(schema)})")
    out: dict[str, Any] = {}
    for key, spec in schema.items():
        path = f"{prefix}{key}"
        if key not in raw:
            if spec.default is REQUIRED:
                raise ScenarioError(f"missing required key {path!r} (expected {_kind(spec)})")
            default = spec.default
            if spec.kind == "table":
                default = _table(default or {}, spec.sub or {}, path + ".")
            if default is not None:
                out[key] = _copy(default)
            continue
        out[key] = _value(raw[key], spec, path)
    return out


def _value(value: Any, spec: F, path: str) -> Any:
    kind = spec.kind
    if kind == "table":
        return _table(value, spec.sub or {}, path + ".")
    if kind == "tables":
        if not isinstance(value, list):
            raise ScenarioError(f"{path}: expected an array of tables, got {_show(value)}")
        return [_table(v, spec.sub or {}, f"{path}.{i}.") for i, v in enumerate(value)]
    if kind == "any":
        return _copy(value)
    if kind == "float":
        if type(value) is int:
            value = float(value)
        if type(value) is not float or not math.isfinite(value):
            raise ScenarioError(f"{path}: expected a finite number, got {_show(value)}")
    elif kind == "int":
        if type(value) is not int:
            raise ScenarioError(f"{path}: expected an integer, got {_show(value)}")
    elif kind == "bool":
        if type(value) is not bool:
            raise ScenarioError(f"{path}: expected true or false, got {_show(value)}")
    elif kind in ("str", "enum"):
        if type(value) is not str:
            raise ScenarioError(f"{path}: expected a string, got {_show(value)}")
        if kind == "enum" and value not in spec.choices:
            raise ScenarioError(f"{path}: expected one of {', '.join(map(repr, spec.choices))}, "
                                f"got {value!r}")
    elif kind == "vec2":
        ok = (isinstance(value, list) and len(value) == 2
              and all(type(v) in (int, float) and math.isfinite(v) for v in value))
        if not ok:
            raise ScenarioError(f"{path}: expected [x, y] of two finite numbers, got {_show(value)}")
        value = [float(v) for v in value]
    if spec.check is not None:
        problem = spec.check(value)
        if problem:
            raise ScenarioError(f"{path}: expected {problem}, got {_show(value)}")
    return value


def _check_semantics(sc: Mapping[str, Any]) -> None:
    ids = [r["id"] for r in sc["robots"]]
    if not ids:
        raise ScenarioError("robots: expected at least one robot")
    seen = set()
    for i, rid in enumerate(ids):
        if rid in seen:
            raise ScenarioError(f"robots.{i}.id: robot id {rid} appears twice")
        seen.add(rid)
    radius = sc["robot"]["radius_m"]
    for i, r in enumerate(sc["robots"]):
        for j, o in enumerate(sc["obstacles"]):
            gap = math.dist(r["start_m"], o["center_m"]) - o["radius_m"] - radius
            if gap <= 0:
                raise ScenarioError(f"robots.{i}.start_m: robot {r['id']} starts inside "
                                    f"obstacles.{j} (overlap {-gap:.3f} m)")
        for k in range(i):
            other = sc["robots"][k]
            if math.dist(r["start_m"], other["start_m"]) <= 2 * radius:
                raise ScenarioError(f"robots.{i}.start_m: robot {r['id']} starts overlapping "
                                    f"robot {other['id']}")
    net = sc["network"]
    problem = models.problem(net)
    if problem:
        raise ScenarioError(problem)
    for i, link in enumerate(net["links"]):
        for key in ("from", "to"):
            if link[key] not in seen:
                raise ScenarioError(f"network.links.{i}.{key}: no robot has id {link[key]}")
    for i, part in enumerate(net["partitions"]):
        groups = part["groups"]
        ok = (isinstance(groups, list) and len(groups) >= 2
              and all(isinstance(g, list) and all(type(r) is int and r in seen for r in g) for g in groups))
        if not ok:
            raise ScenarioError(f"network.partitions.{i}.groups: expected two or more lists of robot ids")
        if part["end_s"] <= part["start_s"]:
            raise ScenarioError(f"network.partitions.{i}.end_s: expected > start_s ({part['start_s']})")
    from zswarm.protocol import safety_checks
    safety_checks.check_trust_shape(sc)
    lie = attacks.problem(sc, {rid: formation.watched_by(sc, rid) for rid in ids})
    if lie:
        raise ScenarioError(lie)
    form = sc["formation"]
    if form["shape"] == "offsets":
        for i, r in enumerate(sc["robots"]):
            if r.get("offset_m") is None:
                raise ScenarioError(f"robots.{i}.offset_m: required when formation.shape = 'offsets'")
    if formation.leader_follower_shape(form):
        if form.get("leader") is None:
            raise ScenarioError("formation.leader: required for leader-follower laws")
        if form["leader"] not in seen:
            raise ScenarioError(f"formation.leader: no robot has id {form['leader']}")
        followers = {f["id"]: f for f in form["followers"]}
        for i, f in enumerate(form["followers"]):
            for key in ("id", "leader"):
                if f[key] not in seen:
                    raise ScenarioError(f"formation.followers.{i}.{key}: no robot has id {f[key]}")
            if f["id"] == form["leader"]:
                raise ScenarioError(f"formation.followers.{i}.id: the formation leader cannot follow")
            if f["l_m"] <= sc["gains"]["lphi_d_m"]:
                raise ScenarioError(f"formation.followers.{i}.l_m: expected > gains.lphi_d_m "
                                    f"({sc['gains']['lphi_d_m']}), got {f['l_m']}")
        missing = seen - set(followers) - {form["leader"]}
        if missing:
            raise ScenarioError(f"formation.followers: robots {sorted(missing)} have no leader slot")
        for fid in followers:  # chains must end at the formation leader
            hops, cur = 0, fid
            while cur != form["leader"]:
                cur = followers[cur]["leader"]
                hops += 1
                if hops > len(followers):
                    raise ScenarioError(f"formation.followers: robot {fid} is in a leader cycle")


def read_toml(path: str, what: str = "scenario") -> dict[str, Any]:
    """A TOML file as a table, or ScenarioError in one line."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ScenarioError(f"{what} file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except OSError as exc:
        raise ScenarioError(f"cannot read {what} {path}: {exc.strerror}") from None


def _bytes_or_none(path: str) -> bytes | None:
    try:
        with open(path, "rb") as fh:
            return fh.read()
    except OSError:
        return None


# a scenario loaded before the process forked (zswarm.launching.forkserver): {its real
# path: (its bytes, the scenario)}, given back once by ``load``
_LOADED_BEFORE_FORK: dict[str, tuple[bytes, dict[str, Any]]] = {}


def load_before_fork(path: str) -> dict[str, Any] | None:
    """Load a scenario for the processes forked after this: in each, ``load`` of the same
    file with no overrides gives it back once while the file's bytes are the same (the fork
    server loads a run's scenario once, not each of its robots: at 100 robots 0.07 s of CPU
    a robot). Returns it (None: a file that does not load, which is not kept: each robot
    then says why itself)."""
    text = _bytes_or_none(path)
    if text is None:
        return None
    try:
        sc = validate(tomllib.loads(text.decode()))
    except Exception:       # whatever it is, each robot meets it again in its own load
        return None
    _LOADED_BEFORE_FORK[os.path.realpath(path)] = (text, sc)
    return sc


def load(path: str, overrides: Sequence[str] = (), seed: int | None = None) -> dict[str, Any]:
    """Read, override and validate a scenario file."""
    from zswarm.protocol.overrides import apply_override
    if not overrides and seed is None and _LOADED_BEFORE_FORK:
        kept = _LOADED_BEFORE_FORK.pop(os.path.realpath(path), None)
        if kept is not None and _bytes_or_none(path) == kept[0]:
            return kept[1]
    raw = read_toml(path)           # a file gone since says so here, in one line
    for item in overrides:
        apply_override(raw, item)
    if seed is not None:
        raw["seed"] = seed
    return validate(raw)


def _kind(spec: F) -> str:
    return {"vec2": "[x, y]", "tables": "an array of tables", "float": "a number",
            "enum": "one of " + "/".join(spec.choices)}.get(spec.kind, f"a {spec.kind}")


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _copy(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy(v) for v in value]
    return value


def dumps(sc: Mapping[str, Any]) -> str:
    """The resolved scenario as TOML (round-trips through ``load``)."""
    import tomli_w
    return tomli_w.dumps(_drop_none(sc))


def fingerprint(sc: Mapping[str, Any]) -> str:
    """16 hex digits of the SHA-256 of the resolved scenario's TOML: equal on every host
    exactly when the world and the robots run the same scenario (file, --set and --seed)."""
    import hashlib
    return hashlib.sha256(dumps(sc).encode("utf-8")).hexdigest()[:16]


def _drop_none(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _drop_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_drop_none(v) for v in value]
    return value


# Convenience accessors shared by world and agents
def robot_ids(sc: Mapping[str, Any]) -> list[int]:
    return [r["id"] for r in sc["robots"]]


def start_of(sc: Mapping[str, Any], robot_id: int) -> dict[str, Any]:
    for r in sc["robots"]:
        if r["id"] == robot_id:
            return dict(r)
    raise ScenarioError(f"--robot: no robot has id {robot_id} (ids: {robot_ids(sc)})")
