"""``zswarm family``: a success rate over formations nobody tuned.

M random formations drawn from one seed, as users write them: N in 5, 10, 20, 50, 100;
polygon, line, wedge, grid or the user's own non-convex ``offsets`` slots (a random
polyomino, ids in random order); spacing 1.0 to 2.5 m; robot radius 0.2 to 0.3 m;
scattered starts with ids in random order; 0 to 3 obstacles on and beside the route, or
a gate of two narrower than the formation; targets 30 to 50 m away. Each runs with the
scenario defaults and nothing tuned, in process (the world and robot cores of a real run,
so the same trajectory), then a table and a JSON file. A member that the scenario's
checks refuse at load (spacing the safety filter cannot rest at, say) is counted as
``refused`` with its one-line reason, apart from the runs: the success rate is over the
members that load. ``--set`` applies to every member: the comparisons
(``safety.filter="off"``; ``network.delay_ms=100 network.loss=0.2``) are families of the
same members.
"""
from __future__ import annotations

import math
import os
import random
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor

from zswarm.protocol import scenario as scn
from zswarm.protocol.overrides import apply_override

SIZES = (5, 10, 20, 50, 100)
SHAPES = ("polygon", "line", "wedge", "grid", "offsets")
START_GAP_M = 1.2          # scattered starts: at least this far apart (centre to centre)


class FamilyError(ValueError):
    """Bad arguments of zswarm family (one line)."""


def member(seed: int, index: int, sizes=SIZES) -> dict:
    """The raw scenario of member ``index`` of family ``seed``: a pure function of both."""
    rng = random.Random(f"zswarm-family:{seed}:{index}")
    n = sizes[index % len(sizes)]
    shape = rng.choice(SHAPES)
    side = round(rng.uniform(1.0, 2.5), 3)
    radius = round(rng.uniform(0.2, 0.3), 3)
    # scattered starts in a square that holds them loosely, ids in random order
    half = 0.5 * math.sqrt(n) * max(side, START_GAP_M) * 1.3
    starts: list[tuple[float, float]] = []
    while len(starts) < n:
        p = (rng.uniform(-half, half), rng.uniform(-half, half))
        if all(math.dist(p, q) >= START_GAP_M for q in starts):
            starts.append(p)
        else:
            half *= 1.0005                      # never stuck: the square grows slowly
    ids = list(range(1, n + 1))
    rng.shuffle(ids)
    robots = [{"id": rid, "start_m": [round(x, 3), round(y, 3)],
               "heading_rad": round(rng.uniform(-math.pi, math.pi), 3)}
              for rid, (x, y) in zip(ids, starts, strict=False)]
    if shape == "offsets":                       # the user's own slots, in no id order
        cells = polyomino(rng, n)
        rng.shuffle(cells)
        for r, (i, j) in zip(robots, cells, strict=True):
            r["offset_m"] = [round(i * side, 3), round(j * side, 3)]
    cx = sum(p[0] for p in starts) / n
    cy = sum(p[1] for p in starts) / n
    bearing = rng.uniform(-math.pi, math.pi)
    distance = rng.uniform(30.0, 50.0)
    target = (cx + distance * math.cos(bearing), cy + distance * math.sin(bearing))
    obstacles = route_obstacles(rng, (cx, cy), bearing, distance, starts, width_m=side * math.sqrt(n),
                                radius_m=radius)
    # the law, gains, filter and assignment are the scenario defaults: nothing tuned; the
    # arrival test is the swarm scenarios' (speed 0.03 m/s, edges within 0.1 m), a user's
    # criterion rather than a gain
    form = {"law": "potential", "shape": shape, "side_m": side}
    if shape == "grid":
        form["columns"] = rng.choice((max(2, round(math.sqrt(n))), max(2, n // 4)))
    return {"name": f"family{seed}-{index}-n{n}-{shape}", "dt_s": 0.05,
            "max_time_s": round(distance / 0.3 + 60.0), "seed": seed,
            "target": {"position_m": [round(target[0], 3), round(target[1], 3)], "tolerance_m": 0.5},
            "robot": {"radius_m": radius},
            "obstacles": obstacles, "robots": robots, "formation": form,
            "arrival": {"speed_tolerance_mps": 0.03, "formation_tolerance_m": 0.1}}


def polyomino(rng: random.Random, n: int) -> list[tuple[int, int]]:
    """n cells of the square lattice grown one neighbour at a time from (0, 0): a connected
    shape, as a rule not convex."""
    cells = [(0, 0)]
    taken = {(0, 0)}
    while len(cells) < n:
        i, j = rng.choice(cells)
        di, dj = rng.choice(((1, 0), (-1, 0), (0, 1), (0, -1)))
        if (i + di, j + dj) not in taken:
            taken.add((i + di, j + dj))
            cells.append((i + di, j + dj))
    return cells


def route_obstacles(rng: random.Random, centre: tuple[float, float], bearing: float, distance: float,
                    starts: list[tuple[float, float]], *, width_m: float, radius_m: float) -> list[dict]:
    """0 to 3 discs on and beside the route, or (one member in four) a gate: two discs
    across the route whose gap is narrower than the formation (0.3 to 0.8 of its width,
    never below four robot radii)."""
    cx, cy = centre
    ux, uy = math.cos(bearing), math.sin(bearing)
    placed: list[tuple[float, float, float]] = []
    if rng.random() < 0.25:
        along = rng.uniform(0.35, 0.6) * distance
        gap = max(4.0 * radius_m + 0.6, rng.uniform(0.3, 0.8) * width_m)
        r = rng.uniform(0.8, 2.0)
        for sign in (-1, 1):
            across = sign * (0.5 * gap + r)
            placed.append((cx + along * ux - across * uy, cy + along * uy + across * ux, r))
    else:
        for k in range(rng.randint(0, 3)):
            along = rng.uniform(0.35, 0.7) * distance
            if k == 0:                                   # the first on the route
                across, r = rng.uniform(-0.5, 0.5), rng.uniform(0.8, 2.0)
            else:                                        # the others beside it
                across = rng.choice((-1, 1)) * rng.uniform(3.0, 7.0)
                r = rng.uniform(0.5, 1.5)
            placed.append((cx + along * ux - across * uy, cy + along * uy + across * ux, r))
    return [{"center_m": [round(ox, 3), round(oy, 3)], "radius_m": round(r, 3)}
            for ox, oy, r in placed if min(math.dist((ox, oy), p) for p in starts) >= r + 2.0]


def run_member(args) -> dict:
    """Run one member in this process; the figures the family table needs."""
    seed, index, sizes, overrides = args
    raw = member(seed, index, sizes)
    for item in overrides:
        apply_override(raw, item)
    drawn = {"index": index, "name": raw["name"], "n": len(raw["robots"]),
             "shape": raw["formation"]["shape"], "obstacles": len(raw["obstacles"])}
    try:
        sc = scn.validate(raw)
    except scn.ScenarioError as exc:             # what a user would be told at load
        return {**drawn, "status": "refused", "ticks": 0, "arrived": False, "contacts": 0,
                "success": False, "arrival_s": None, "min_pair_distance_m": None,
                "min_obstacle_clearance_m": None, "formation_error_final_m": None,
                "filter_active_share": 0.0, "filter_infeasible_ticks": 0, "lie_suspicions": 0,
                "reason": str(exc)}
    from zswarm.centralized import InProcess
    ref = InProcess(sc)
    ref.run()
    world = ref.world
    m = world.metrics()
    shares = [v["active_share"] for v in m["safety_filter"].values()]
    return {**drawn, "status": world.status, "ticks": m["ticks"], "arrived": m["arrived"],
            "contacts": len(m["collisions"]),
            "success": bool(m["arrived"] and not m["collisions"]),
            "arrival_s": m["arrival_time_s"], "min_pair_distance_m": m["min_pair_distance_m"],
            "min_obstacle_clearance_m": m["min_obstacle_clearance_m"],
            "formation_error_final_m": m["formation_error_final_m"],
            "filter_active_share": sum(shares) / len(shares) if shares else 0.0,
            "filter_infeasible_ticks": sum(v["infeasible_ticks"] for v in m["safety_filter"].values()),
            # safety.trust = "check": a family has no liar, so each one is a false alarm
            "lie_suspicions": len(ref.reports.suspicions),
            "reason": m["stall_reason"]}


def tally(rows: list[dict]) -> dict:
    """The family's figures over ``rows`` (one per member)."""
    arrivals = [r["arrival_s"] for r in rows if r["arrival_s"] is not None]
    ran = [r for r in rows if r["status"] != "refused"]
    return {"members": len(rows), "refused": len(rows) - len(ran),
            "success_rate": sum(r["success"] for r in ran) / len(ran) if ran else 0.0,
            "contacts_total": sum(r["contacts"] for r in rows),
            "stalled": sum(r["status"] == "stalled" for r in rows),
            "timeouts": sum(r["status"] == "timeout" for r in rows),
            "arrival_s_median": statistics.median(arrivals) if arrivals else None,
            "filter_active_share": (sum(r["filter_active_share"] for r in ran) / len(ran)
                                    if ran else 0.0),
            "filter_infeasible_ticks": sum(r["filter_infeasible_ticks"] for r in rows),
            "lie_suspicions_total": sum(r.get("lie_suspicions", 0) for r in rows)}


def parse_sizes(text: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise FamilyError(f"--n: expected robot counts like 5,10,20,50, got {text!r}") from None
    if not sizes or min(sizes) < 2:
        raise FamilyError(f"--n: expected robot counts of 2 or more, got {text!r}")
    return sizes


def main(*, members: int, seed: int, overrides: list[str], jobs: int, json_path: str | None,
         sizes=SIZES) -> dict:
    """Run the family; print its table; write ``json_path``. Returns the JSON document."""
    if members < 1:
        raise FamilyError(f"--members: expected 1 or more, got {members}")
    for item in overrides:                     # a bad --set fails before anything runs
        try:
            scn.validate(_overridden(member(seed, 0, sizes), item))
        except scn.ScenarioError:
            try:
                scn.validate(member(seed, 0, sizes))
            except scn.ScenarioError:
                continue                       # the member itself is refused, not the --set
            raise
    from tqdm import tqdm
    tasks = [(seed, k, tuple(sizes), tuple(overrides)) for k in range(members)]
    rows: list[dict] = []
    with tqdm(total=members, unit="member", file=sys.stderr, desc="family") as bar:
        if jobs <= 1:
            for t in tasks:
                rows.append(run_member(t))
                bar.update(1)
        else:
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                for row in pool.map(run_member, tasks):
                    rows.append(row)
                    bar.update(1)
    doc = {"seed": seed, "overrides": list(overrides), "sizes": list(sizes), **tally(rows),
           "by_n": {str(n): tally([r for r in rows if r["n"] == n]) for n in sizes
                    if any(r["n"] == n for r in rows)},
           "runs": rows}
    print(table(doc))
    if json_path:
        from zswarm.world.record import write_json_atomic
        os.makedirs(os.path.dirname(os.path.abspath(json_path)), exist_ok=True)
        write_json_atomic(json_path, doc)
    return doc


def _overridden(raw: dict, item: str) -> dict:
    apply_override(raw, item)
    return raw


def table(doc: dict) -> str:
    """The family's figures as a text table, one row per N and one for all."""
    head = ("N", "members", "refused", "success", "contacts", "stalled", "timeouts",
            "arrival_s_median", "filter_active")
    lines = []
    for label, t in [*doc["by_n"].items(), ("all", doc)]:
        med = t["arrival_s_median"]
        lines.append((label, str(t["members"]), str(t["refused"]), f"{t['success_rate']:.2f}",
                      str(t["contacts_total"]),
                      str(t["stalled"]), str(t["timeouts"]), "-" if med is None else f"{med:.1f}",
                      f"{t['filter_active_share']:.3f}"))
    widths = [max(len(h), *(len(r[k]) for r in lines)) for k, h in enumerate(head)]
    fmt = "  ".join(f"{{:>{w}}}" for w in widths)
    out = [fmt.format(*head)] + [fmt.format(*r) for r in lines]
    out.append("  (success: of the members that load; refused: what load said no to, in one line)")
    if doc.get("lie_suspicions_total"):
        out.append(f"  lie suspicions (safety.trust on; no member lies: false alarms): "
                   f"{doc['lie_suspicions_total']}")
    failed = [r for r in doc["runs"] if not r["success"]]
    for r in failed[:20]:
        out.append(f"  not a success: {r['name']}: {r['status']}, {r['contacts']} contacts"
                   + (f" ({r['reason']})" if r["reason"] else ""))
    return "\n".join(out)
