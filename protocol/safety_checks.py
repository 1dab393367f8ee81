"""What the safety certificate needs of a scenario, checked at load (one line per refusal,
naming the key and the smallest value that works): zswarm.protocol.scenario calls
``fill_and_check`` on every validated scenario. The numbers are zswarm.protocol.envelope's,
the same the filter builds its rows from.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from zswarm.protocol import envelope, formation, graphs
from zswarm.protocol.errors import ScenarioError

SENSING_WITHOUT_FILTER_M = 2.0      # the range sensor's default when the filter is off


def first_sight_m(sc: dict[str, Any]) -> float:
    """The shortest range sensor the certificate holds with (envelope.first_sight_range_m)."""
    rob, saf = sc["robot"], sc["safety"]
    return envelope.first_sight_range_m(
        radius_m=rob["radius_m"], point_m=saf["point_m"], margin_m=saf["margin_m"],
        brake_share=saf["brake_share"], max_speed_mps=rob["max_speed_mps"],
        max_omega_radps=rob["max_omega_radps"], max_accel_mps2=rob["max_accel_mps2"],
        max_angular_accel_radps2=rob["max_angular_accel_radps2"], dt_s=sc["dt_s"])


def smallest_spacing_m(sc: dict[str, Any]) -> float:
    saf = sc["safety"]
    return envelope.smallest_spacing_m(sc["robot"]["radius_m"], saf["point_m"], saf["margin_m"])


def safety_said(sc: dict[str, Any], sense: float) -> str:
    return f"safety.filter = {sc['safety']['filter']!r}, robot.sensing_radius_m = {sense:g}"


def _check_trust(sc: dict[str, Any], sense: float, on: bool) -> None:
    """What ``safety.trust`` needs of the safety filter: it and its range sensor (the
    formation's part is ``check_trust_shape``, checked before the graph is built)."""
    trust = sc["safety"].get("trust", "off")
    if trust != "off" and (sense <= 0 or not on):
        raise ScenarioError(
            f"safety.trust: {trust!r} drops a robot caught lying from the law and leaves it to the "
            "safety filter's range sensor, so it needs both (safety.filter = 'barrier' and "
            f"robot.sensing_radius_m > 0; here {safety_said(sc, sense)})")


def check_trust_shape(sc: Mapping[str, Any]) -> None:
    """What ``safety.trust = "resilient"`` needs of the formation (before its graph is built):
    a potential law, a fixed slot frame and enough robots for the robust graph."""
    f = formation.trims(sc)
    form = sc["formation"]
    if f > 0 and formation.leader_follower_law(form):
        raise ScenarioError(f"safety.trust: 'resilient' trims the potential law's neighbour terms; "
                            f"formation.law = {form['law']!r} follows one leader, so there is "
                            "nothing to trim (expected trust = 'check')")
    if f > 0 and not formation.assigns_optimally(form):
        raise ScenarioError("safety.trust: 'resilient' needs formation.assign = 'optimal' (its fixed "
                            "slot frame gives each robot the centroid from its own pose; under "
                            "'ids' the estimate reads the neighbours' claims, untrimmed)")
    n, need = len(sc["robots"]), graphs.robust_robots_min(2 * f + 1)
    if f > 0 and n < need:
        raise ScenarioError(f"safety.trust_f: {f} needs a {2 * f + 1}-robust formation graph, which "
                            f"takes at least {need} robots; the scenario has {n} (expected "
                            f"trust_f <= {max(0, (n - 1) // 4)})")


def fill_and_check(sc: dict[str, Any]) -> None:
    """Fill the range sensor's default and refuse (ScenarioError) what breaks the
    certificate or cannot come to rest: a sensor too short for the speeds, slots closer
    than the filter lets robots rest, a target inside an obstacle, a formation that cannot
    rest at the target clear of the obstacles."""
    rob = sc["robot"]
    on = formation.filter_on(sc)
    need = first_sight_m(sc)
    need_cm = math.ceil(need * 100.0) / 100.0          # said and filled to the centimetre up
    if rob.get("sensing_radius_m") is None:
        rob["sensing_radius_m"] = round(need_cm, 2) if on else SENSING_WITHOUT_FILTER_M
    sense = rob["sensing_radius_m"]
    if on and 0 < sense < need - 1e-9:
        raise ScenarioError(
            f"robot.sensing_radius_m: {sense:g} m is shorter than the safety filter's first-sight "
            f"range {need:.2f} m (a robot first sensed at the edge may close too fast to stop); "
            f"expected >= {need_cm:.2f}, 0 (every robot hears every pose) "
            f"or no value (the range is then {need_cm:.2f} m)")
    _check_trust(sc, sense, on)
    target = sc["target"]["position_m"]
    for j, o in enumerate(sc["obstacles"]):
        gap = math.dist(target, o["center_m"]) - o["radius_m"] - rob["radius_m"]
        if gap < 0:
            raise ScenarioError(f"target.position_m: inside obstacles.{j} (a robot's disc there "
                                f"overlaps it by {-gap:.3f} m)")
    if on and len(sc["robots"]) > 1:
        _check_spacing(sc, ScenarioError)
    if sc["obstacles"] and not formation.leader_follower_shape(sc["formation"]):
        _check_rest_at_target(sc, on)


REST_STEPS = 720          # rotations of the formation tried about the target


def _check_rest_at_target(sc: dict[str, Any], on: bool) -> None:
    """The formation can come to rest at the target: its slots about their centroid (the
    potential law brings the centroid to the target, in any rotation; mirrored too where
    ``formation.reflection = "allow"``) clear every obstacle by the distance a robot rests
    at (its radius; with the filter on, also 2 x safety.point_m + safety.margin_m: the
    point keeps the filter's distance whatever the heading) in at least one rotation.
    Refused only when none does even with the slack of the rotations' grid, so no
    formation that can rest is refused."""
    import numpy as np
    pts = formation.slots(sc)
    xy = np.array([pts[i] for i in sorted(pts)], dtype=float)
    xy -= xy.mean(axis=0)
    saf, rob = sc["safety"], sc["robot"]
    extra = rob["radius_m"] + (2.0 * saf["point_m"] + saf["margin_m"] if on else 0.0)
    centres = np.array([o["center_m"] for o in sc["obstacles"]], dtype=float)
    need = np.array([o["radius_m"] for o in sc["obstacles"]], dtype=float) + extra
    angle = np.linspace(0.0, 2.0 * math.pi, REST_STEPS, endpoint=False)
    c, s = np.cos(angle), np.sin(angle)
    shapes = [xy] + ([xy * np.array([1.0, -1.0])] if sc["formation"]["reflection"] == "allow" else [])
    slack = float(np.hypot(xy[:, 0], xy[:, 1]).max()) * math.pi / REST_STEPS   # half a step's arc
    best, worst_obstacle = -math.inf, 0
    target = np.array(sc["target"]["position_m"], dtype=float)
    for shape in shapes:
        x = target[0] + c[:, None] * shape[None, :, 0] - s[:, None] * shape[None, :, 1]   # rot x slot
        y = target[1] + s[:, None] * shape[None, :, 0] + c[:, None] * shape[None, :, 1]
        gap = np.hypot(x[:, :, None] - centres[None, None, :, 0],
                       y[:, :, None] - centres[None, None, :, 1]) - need[None, None, :]
        per_rotation = gap.min(axis=(1, 2))
        k = int(per_rotation.argmax())
        if per_rotation[k] > best:
            best, worst_obstacle = float(per_rotation[k]), int(gap[k].min(axis=0).argmin())
    if best + slack >= 0.0:
        return
    o = sc["obstacles"][worst_obstacle]
    clearance = "robot.radius_m + 2 x safety.point_m + safety.margin_m" if on else "robot.radius_m"
    raise ScenarioError(
        f"obstacles.{worst_obstacle}: the formation cannot rest at target.position_m: in every "
        f"rotation about the target a slot lies within {o['radius_m'] + extra:.2f} m of this "
        f"obstacle's centre (its radius + {clearance}); move the target or the obstacle, or "
        "change the formation's size")


def _check_spacing(sc: dict[str, Any], error: type[Exception]) -> None:
    """Slots the filter lets two robots rest at: their points keep D_s whatever their
    headings, so slots closer than D_s + 2 d are refused, naming the key that sets them."""
    pts = formation.slots(sc)
    ids = sorted(pts)
    need = smallest_spacing_m(sc)
    best = math.inf
    pair = (0, 0)
    xy = [pts[i] for i in ids]
    for a in range(len(ids)):
        for b in range(a):
            dist = math.dist(xy[a], xy[b])
            if dist < best:
                best, pair = dist, (ids[b], ids[a])
    if best >= need - 1e-9:
        return
    form = sc["formation"]
    if form["shape"] == "offsets":
        key = "robots.offset_m"
    elif formation.leader_follower_shape(form):
        key = "formation.followers"
    else:
        key = "formation.side_m"
    scale = f"; formation.side_m >= {math.ceil(form['side_m'] * need / best * 100) / 100:.2f} works" \
        if key == "formation.side_m" else ""
    raise error(f"{key}: the slots of robots {pair[0]} and {pair[1]} are {best:.2f} m apart, closer "
                f"than the safety filter lets two robots rest ({need:.2f} m: 2 x robot.radius_m + "
                f"4 x safety.point_m + safety.margin_m){scale}")
