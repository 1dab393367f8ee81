"""Formation shapes, the sparse rigid graph, the whole-shape error."""
import math

import numpy as np
import pytest

from tests.conftest import SCENARIOS
from zswarm.protocol import formation, graphs
from zswarm.protocol import scenario as scn


@pytest.mark.parametrize("shape", ["polygon", "line", "wedge", "grid"])
@pytest.mark.parametrize("n", [3, 10, 30, 100])
def test_graph_determines_the_shape(shape, n):
    pts = formation.shape_points(shape, n, 1.5)
    ids = tuple(range(1, n + 1))
    edges = formation._edges(ids, tuple(pts), 6, 0)
    pairs = [(a - 1, b - 1) for a, b, _ in edges]
    p = np.array(pts)
    # generic rigidity: the rank test at the (slightly perturbed) slots
    assert graphs.rigidity_rank(graphs.generic(p), pairs) == 2 * n - 3
    deg = np.bincount(np.array(pairs).ravel(), minlength=n)
    assert deg.min() >= min(3, n - 1)
    if n > formation.COMPLETE_UP_TO:
        assert len(edges) < n * (n - 1) / 2 and deg.max() <= 12      # O(k) per robot
    for a, b, d in edges:
        assert d == pytest.approx(math.dist(pts[a - 1], pts[b - 1]))
    if shape == "line":           # collinear: the 2-step edges force each triple straight
        assert all((k, k + 2) in {(a - 1, b - 1) for a, b, _ in edges} for k in range(n - 2))


def test_shape_error_catches_a_mirror_image_that_edges_miss():
    sc = scn.load(f"{SCENARIOS}/swarm_10.toml")
    slots = formation.slots(sc)
    mirrored = {i: (x, -y) for i, (x, y) in slots.items()}
    edges = formation.edges(sc)
    for i, j, d in edges:
        assert math.dist(mirrored[i], mirrored[j]) == pytest.approx(d)   # every edge exact
    assert formation.shape_error(mirrored, slots) > 1.0                   # the shape is not
    rot = {i: (math.cos(0.7) * x - math.sin(0.7) * y + 5, math.sin(0.7) * x + math.cos(0.7) * y - 2)
           for i, (x, y) in slots.items()}
    assert formation.shape_error(rot, slots) < 1e-9                       # rigid motion: 0


def test_lost_robot_leaves_the_rest_in_their_slots():
    sc = scn.load(f"{SCENARIOS}/swarm_10.toml")
    r = formation.reformed(sc, set(range(1, 11)) - {5})
    assert 5 not in formation.slots(r)
    assert all(5 not in (i, j) for i, j, _ in formation.edges(r))
    old = formation.slots(sc)
    assert all(formation.slots(r)[i] == pytest.approx(old[i]) for i in formation.slots(r))


def _scattered(n, seed):
    rng = np.random.default_rng(seed)
    robots = [{"id": k + 1, "start_m": [float(x), float(y)], "heading_rad": 0.0}
              for k, (x, y) in enumerate(rng.uniform(-6, 6, size=(n, 2)))]
    return {"robots": robots, "target": {"position_m": [40.0, 5.0]},
            "formation": {"shape": "wedge", "side_m": 1.5, "law": "potential", "assign": "optimal"}}


def test_optimal_assignment_is_the_cheapest_and_ignores_list_order():
    """CAPT: the slots at the starts' centroid facing the target; the assignment minimises
    the sum of squared start-to-slot distances (no permutation of a small case does better),
    and permuting the robots in the file permutes nothing: each robot keeps its slot."""
    import itertools
    sc = _scattered(6, 3)
    got = formation.assignment(sc)
    assert sorted(got.values()) == list(range(6))
    pts = np.array(formation.shape_points("wedge", 6, 1.5))
    starts = np.array([r["start_m"] for r in sc["robots"]])
    centre = starts.mean(axis=0)
    heading = math.atan2(5.0 - centre[1], 40.0 - centre[0])
    c, s = math.cos(heading), math.sin(heading)
    placed = centre + (pts - pts.mean(axis=0)) @ np.array([[c, s], [-s, c]])

    def cost(order):
        return sum(float(np.sum((starts[k] - placed[order[k]]) ** 2)) for k in range(6))
    best = min(cost(p) for p in itertools.permutations(range(6)))
    assert cost([got[r["id"]] for r in sc["robots"]]) == pytest.approx(best)
    shuffled = dict(sc, robots=list(reversed(sc["robots"])))
    assert formation.assignment(shuffled) == got
    # ids swapped between two starts: their slots swap with them
    swapped = [dict(r) for r in sc["robots"]]
    swapped[0]["id"], swapped[1]["id"] = swapped[1]["id"], swapped[0]["id"]
    again = formation.assignment(dict(sc, robots=swapped))
    assert again[1] == got[2] and again[2] == got[1]
    assert {k: v for k, v in again.items() if k > 2} == {k: v for k, v in got.items() if k > 2}


def test_ids_assignment_and_pinned_slots_keep_the_file_order():
    sc = _scattered(5, 1)
    sc["formation"]["assign"] = "ids"
    assert formation.assignment(sc) == {r["id"]: k for k, r in enumerate(sc["robots"])}
    lf = scn.load(f"{SCENARIOS}/paper_leader_follower.toml", ["formation.assign=optimal"])
    assert formation.assignment(lf) == {1: 0, 2: 1, 3: 2}


def test_offsets_are_assigned_like_a_shape_unless_ids_are_asked_for():
    """The user's own slots: by default (assign = "optimal") the offsets given are the
    shape's slots and robots take them by the cheapest assignment (ids in any order, no
    crossing paths to a pinned slot); ``assign = "ids"`` keeps each robot's own; after a
    loss the rest keep the slots they had."""
    sc = _scattered(6, 4)
    sc["formation"] = {"shape": "offsets", "law": "potential", "assign": "optimal"}
    given = [(0.0, 0.0), (1.5, 0.0), (3.0, 0.0), (3.0, 1.5), (3.0, 3.0), (0.0, 1.5)]   # an L
    for r, p in zip(reversed(sc["robots"]), given, strict=True):
        r["offset_m"] = list(p)
    slots = formation.slots(sc)
    assert sorted(slots.values()) == sorted(given)
    assert formation.slots(dict(sc, robots=list(reversed(sc["robots"])))) == slots
    pinned = formation.slots(dict(sc, formation=dict(sc["formation"], assign="ids")))
    assert pinned == {r["id"]: tuple(r["offset_m"]) for r in sc["robots"]}
    kept = formation.slots(formation.reformed(sc, set(slots) - {3}))
    assert all(kept[i] == pytest.approx(slots[i]) for i in kept)
