"""Formation shapes, the sparse rigid graph, the whole-shape error."""
import math

import numpy as np
import pytest

from zswarm.protocol import formation
from zswarm.protocol import scenario as scn
from tests.conftest import SCENARIOS


@pytest.mark.parametrize("shape", ["polygon", "line", "wedge", "grid"])
@pytest.mark.parametrize("n", [3, 10, 30, 100])
def test_graph_determines_the_shape(shape, n):
    pts = formation.shape_points(shape, n, 1.5)
    ids = tuple(range(1, n + 1))
    edges = formation._edges(ids, tuple(pts), 6)
    pairs = [(a - 1, b - 1) for a, b, _ in edges]
    p = np.array(pts)
    # generic rigidity: the rank test at the (slightly perturbed) slots
    assert formation.rigidity_rank(formation.generic(p), pairs) == 2 * n - 3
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
