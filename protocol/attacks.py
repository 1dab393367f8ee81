"""Lies about position as scenario input (``[[attacks]]``): one robot's own process publishes
poses that are not where it is, as a compromised host would. Everything of this fault is
here: its keys and their meanings, its checks at load, its record, and the lie itself (pure
maths on the robot's true pose; the robot's core applies it where it makes its pose, so the
in-process reference lies alike and a distributed lockstep run equals it byte for byte).

Kinds (the lie holds for poses of ``start_s <= t < end_s``):
- ``offset``: the true position plus ``offset_m``.
- ``drift``: the true position plus ``drift_mps`` times the time since ``start_s``.
- ``replay``: the robot's own true pose of ``replay_lag_s`` before (its kinematics too).
- ``stubborn``: the true pose at ``start_s``, at rest, for ever.
- ``aimed``: the mirror of ``victim``'s position through the attacker's real body: a victim
  that keeps its spacing to the claim closes on the real body (to half of it). The victim
  must be a robot whose poses the attacker takes.
"""
from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from zswarm.protocol.schema import REQUIRED, F, non_negative, positive

KINDS = ("offset", "drift", "replay", "stubborn", "aimed")
# the defence's checks (zswarm.agents.trust), by their codes on the wire (Report.suspects)
RANGE_SENSOR, MOTION_LIMITS = 1, 2
CHECKS = {RANGE_SENSOR: "range-sensor", MOTION_LIMITS: "motion-limits"}
NEEDS = {"offset": "offset_m", "drift": "drift_mps", "replay": "replay_lag_s", "aimed": "victim"}

SCHEMA = F("tables", [], sub={
    "robot": F("int", REQUIRED, positive),
    "kind": F("enum", REQUIRED, choices=KINDS),
    "start_s": F("float", 0.0, non_negative),
    "end_s": F("float", None, positive),
    "offset_m": F("vec2", None),
    "drift_mps": F("vec2", None),
    "replay_lag_s": F("float", None, positive),
    "victim": F("int", None, positive),
})

MEANINGS = {
    "attacks": "robots whose own process publishes lies about their position (a compromised host)",
    "attacks.N.robot": "the lying robot",
    "attacks.N.kind": "offset, drift, replay, stubborn or aimed (zswarm.protocol.attacks)",
    "attacks.N.start_s": "the lie holds for poses from this simulated time on",
    "attacks.N.end_s": "... until this one (exclusive; none: to the end)",
    "attacks.N.offset_m": "offset: added to the true position",
    "attacks.N.drift_mps": "drift: its velocity away from the true position",
    "attacks.N.replay_lag_s": "replay: how old the true pose it repeats is",
    "attacks.N.victim": "aimed: the robot it means to pull into its real body",
}


def problem(sc: Mapping[str, Any], watched_by: Mapping[int, list[int]]) -> str | None:
    """What is wrong with a validated scenario's ``[[attacks]]`` (None: nothing), in one
    line naming the key. ``watched_by``: each robot's watched robots."""
    ids = {r["id"] for r in sc["robots"]}
    spans: dict[int, list[tuple[float, float]]] = {}
    for i, a in enumerate(sc["attacks"]):
        where = f"attacks.{i}"
        if a["robot"] not in ids:
            return f"{where}.robot: no robot has id {a['robot']}"
        need = NEEDS.get(a["kind"])
        if need is not None and a.get(need) is None:
            return f"{where}.{need}: required for kind = {a['kind']!r}"
        for key in NEEDS.values():
            if key != need and a.get(key) is not None:
                return f"{where}.{key}: not a parameter of kind = {a['kind']!r}"
        end = math.inf if a.get("end_s") is None else a["end_s"]
        if end <= a["start_s"]:
            return f"{where}.end_s: expected > start_s ({a['start_s']})"
        if a["kind"] == "aimed":
            v = a["victim"]
            if v == a["robot"] or v not in ids:
                return f"{where}.victim: expected another robot of the run, got {v}"
            if v not in watched_by.get(a["robot"], []):
                return (f"{where}.victim: robot {a['robot']} does not take robot {v}'s poses "
                        f"(it takes {watched_by.get(a['robot'], [])}), so it cannot aim at it")
        for s, e in spans.get(a["robot"], []):
            if a["start_s"] < e and s < end:
                return f"{where}: robot {a['robot']} already lies in [{s:g}, {e:g}) s"
        spans.setdefault(a["robot"], []).append((a["start_s"], end))
    return None


@dataclass(frozen=True, slots=True, kw_only=True)
class Attack:
    robot: int
    kind: str
    start_s: float
    end_s: float                         # math.inf: to the end
    offset_m: tuple[float, float] = (0.0, 0.0)
    drift_mps: tuple[float, float] = (0.0, 0.0)
    replay_lag_s: float = 0.0
    victim: int = 0

    def on(self, t_s: float) -> bool:
        return self.start_s <= t_s + 1e-9 < self.end_s

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"robot": self.robot, "kind": self.kind, "start_s": self.start_s,
                               "end_s": None if math.isinf(self.end_s) else self.end_s}
        key = NEEDS.get(self.kind)
        if key is not None:
            value = getattr(self, key)
            out[key] = list(value) if isinstance(value, tuple) else value
        return out


def attacks_of(sc: Mapping[str, Any], robot_id: int | None = None) -> tuple[Attack, ...]:
    """The scenario's attacks (of ``robot_id`` only, when given), as records."""
    out = []
    for a in sc.get("attacks", []):
        if robot_id is not None and a["robot"] != robot_id:
            continue
        offset, drift = a.get("offset_m") or (0.0, 0.0), a.get("drift_mps") or (0.0, 0.0)
        out.append(Attack(robot=a["robot"], kind=a["kind"], start_s=a["start_s"],
                          end_s=math.inf if a.get("end_s") is None else a["end_s"],
                          offset_m=(float(offset[0]), float(offset[1])),
                          drift_mps=(float(drift[0]), float(drift[1])),
                          replay_lag_s=a.get("replay_lag_s") or 0.0, victim=a.get("victim") or 0))
    return tuple(out)


# (x_m, y_m, theta_rad, v_mps, omega_radps): a pose's kinematics
Kinematics = tuple[float, float, float, float, float]


class Liar:
    """One robot's lies: ``claim`` turns its true kinematics at ``t_s`` into what it
    publishes. Keeps what its kinds need (its own past poses for ``replay``, its pose at the
    start for ``stubborn``)."""

    def __init__(self, attacks: tuple[Attack, ...], dt_s: float) -> None:
        self.attacks = attacks
        lag_ticks = max([round(a.replay_lag_s / dt_s) for a in attacks if a.kind == "replay"] or [0])
        self.history: deque[Kinematics] = deque(maxlen=lag_ticks + 1)
        self.frozen: dict[int, Kinematics] = {}          # attack index -> its first true pose

    def claim(self, t_s: float, true: Kinematics, victim_xy: Mapping[int, tuple[float, float]]) -> Kinematics:
        """What the robot publishes for its true kinematics ``true`` at ``t_s``;
        ``victim_xy``: where it holds each robot it takes poses of (for ``aimed``)."""
        self.history.append(true)
        for i, a in enumerate(self.attacks):
            if not a.on(t_s):
                continue
            x, y, th, v, w = true
            if a.kind == "offset":
                return (x + a.offset_m[0], y + a.offset_m[1], th, v, w)
            if a.kind == "drift":
                span = t_s - a.start_s
                return (x + a.drift_mps[0] * span, y + a.drift_mps[1] * span, th, v, w)
            if a.kind == "replay":
                return self.history[0]
            if a.kind == "stubborn":
                fx, fy, fth, _, _ = self.frozen.setdefault(i, true)
                return (fx, fy, fth, 0.0, 0.0)
            if a.kind == "aimed":
                at = victim_xy.get(a.victim)
                if at is None:
                    return true
                return (2 * x - at[0], 2 * y - at[1], th, v, w)
        return true
