"""The desired formation: slot positions and the desired-distance graph.

Shared by the world (formation error) and the agents (pair forces), so it is part of
the contract. Slots are in a formation frame; only their relative geometry matters.
"""
from __future__ import annotations

import math


def slots(sc: dict) -> dict[int, tuple[float, float]]:
    """Slot of each robot id in the formation frame."""
    form = sc["formation"]
    robots = sc["robots"]
    if form["shape"] == "offsets":
        return {r["id"]: tuple(r["offset_m"]) for r in robots}
    if form["shape"] == "lphi" or form["law"] in ("lphi", "combined"):
        return lphi_slots(sc)
    n = len(robots)
    if n == 1:
        return {robots[0]["id"]: (0.0, 0.0)}
    if n == 2:
        return {robots[0]["id"]: (0.0, 0.0), robots[1]["id"]: (form["side_m"], 0.0)}
    radius = form["side_m"] / (2.0 * math.sin(math.pi / n))
    return {r["id"]: (radius * math.cos(math.pi / 2 + 2 * math.pi * k / n),
                      radius * math.sin(math.pi / 2 + 2 * math.pi * k / n))
            for k, r in enumerate(robots)}


def lphi_slots(sc: dict) -> dict[int, tuple[float, float]]:
    """Axle-centre slots in the leader's frame (leader at the origin heading along +x), with
    every robot heading along +x as in steady straight motion: a follower's reference
    point, d ahead of its axle, sits at distance l and bearing phi (counter-clockwise)
    from its own leader's axle centre."""
    form = sc["formation"]
    d = sc["gains"]["lphi_d_m"]
    followers = {f["id"]: f for f in form["followers"]}
    out = {form["leader"]: (0.0, 0.0)}

    def place(rid):
        if rid in out:
            return out[rid]
        f = followers[rid]
        lx, ly = place(f["leader"])
        out[rid] = (lx + f["l_m"] * math.cos(f["phi_rad"]) - d, ly + f["l_m"] * math.sin(f["phi_rad"]))
        return out[rid]

    for rid in followers:
        place(rid)
    return out


def edges(sc: dict) -> list[tuple[int, int, float]]:
    """Desired-distance edges (i, j, d_ij) with i < j: every pair of robots."""
    s = slots(sc)
    ids = sorted(s)
    return [(i, j, math.dist(s[i], s[j])) for a, i in enumerate(ids) for j in ids[a + 1:]]


def neighbours(sc: dict, robot_id: int) -> dict[int, float]:
    """The robots robot_id is bound to, with the desired distance to each."""
    out = {}
    for i, j, d in edges(sc):
        if i == robot_id:
            out[j] = d
        elif j == robot_id:
            out[i] = d
    return out


def reformed(sc: dict, live) -> dict:
    """The scenario as the robots still alive fly it, a rule every process computes the
    same way from the same live set:

    - the lost robots leave ``robots``; a regular polygon closes up into a polygon of the
      remaining robots with the same side; explicit offsets keep their slots;
    - leader-follower: if the formation leader is lost, the lowest live id leads; every
      follower whose chain to the leader passes through a lost robot (or whose leader
      changed) re-targets its slot to the new leader directly: its reference point's slot
      in the old formation frame, seen from the new leader's slot, gives the new (l, phi).
    """
    live = set(live)
    ids = [r["id"] for r in sc["robots"]]
    if live >= set(ids):
        return sc
    out = dict(sc)
    out["robots"] = [r for r in sc["robots"] if r["id"] in live]
    form = sc["formation"]
    if not (form["shape"] == "lphi" or form["law"] in ("lphi", "combined")) or not out["robots"]:
        return out
    d = sc["gains"]["lphi_d_m"]
    old = lphi_slots(sc)
    leader = form["leader"] if form["leader"] in live else min(live)
    by_id = {f["id"]: f for f in form["followers"]}

    def chain_ok(rid):
        cur = rid
        while cur != form["leader"]:
            cur = by_id[cur]["leader"]
            if cur not in live:
                return False
        return True
    followers = []
    for f in form["followers"]:
        if f["id"] not in live or f["id"] == leader:
            continue
        if leader == form["leader"] and chain_ok(f["id"]):
            followers.append(f)
            continue
        ref = (old[f["id"]][0] + d, old[f["id"]][1])
        lx, ly = old[leader]
        followers.append({"id": f["id"], "leader": leader, "l_m": math.dist(ref, (lx, ly)),
                          "phi_rad": math.atan2(ref[1] - ly, ref[0] - lx)})
    out["formation"] = dict(form, leader=leader, followers=followers)
    return out
