"""The world's checks on Python floats (up to SCALAR_UP_TO robots) against the same checks on
numpy arrays: bit for bit, on random states, obstacles, edges and lost robots."""
import numpy as np

from zswarm.protocol.config import Obstacle
from zswarm.world import checks
from zswarm.world.physics import SCALAR_UP_TO


def monitors(rng, n, kinds=(checks.Monitor, checks.Monitor)):
    """One monitor of each of ``kinds`` (Monitor classes) over the same random robots,
    obstacles and edges (one edge to a robot not in the run)."""
    ids = [int(i) for i in rng.choice(np.arange(1, 40), size=n, replace=False)]
    obstacles = [Obstacle(center_m=(float(x), float(y)), radius_m=float(r))
                 for x, y, r in zip(rng.uniform(-5, 5, 3), rng.uniform(-5, 5, 3), rng.uniform(0.2, 1.5, 3),
                                    strict=True)][:int(rng.integers(0, 4))]
    pairs = [(ids[a], ids[b]) for a in range(n) for b in range(a + 1, n)]
    picked = rng.permutation(len(pairs))[:int(rng.integers(0, len(pairs) + 1))] if pairs else []
    edges = [(pairs[k][0], pairs[k][1], float(rng.uniform(0.5, 3.0))) for k in picked]
    edges.append((ids[0], 999, 1.0))                 # an edge to a robot not in the run
    return [kind(ids, obstacles, edges, 0.2, (3.0, 4.0)) for kind in kinds]


def test_the_float_checks_are_the_array_checks_bit_for_bit():
    rng = np.random.default_rng(7)
    for trial in range(1500):
        n = int(rng.integers(1, SCALAR_UP_TO + 1))
        floats, arrays = monitors(rng, n)
        # robots close together (contacts, episodes that begin and end) and far apart
        spread = float(rng.choice([0.3, 2.0, 8.0]))
        for tick in range(4):
            state = np.column_stack([rng.normal(0, spread, (n, 2)) * 10.0 ** rng.integers(-2, 2),
                                     rng.uniform(-4, 4, n), rng.normal(0, 1, n), rng.normal(0, 1, n)])
            live = None if rng.random() < 0.5 else set(floats.ids[:int(rng.integers(0, n + 1))])
            got = floats.observe_floats(tick, 0.05 * tick, state, live)
            want = arrays.observe_arrays(tick, 0.05 * tick, state, live)
            assert got == want, trial
            for name in ("min_pair_m", "min_clearance_m", "min_clearance_by_robot", "contacts",
                         "collisions", "last_formation_error_m", "sq_err_sum", "sq_err_count"):
                assert getattr(floats, name) == getattr(arrays, name), (trial, name)
            target = rng.normal(0, 5, 2).tolist()
            with_floats = checks.centroid_distance(state, target)
            assert with_floats == float(np.hypot(*(state[:, :2].mean(axis=0) - np.asarray(target)))), trial


def test_the_range_sensor_on_floats_is_the_one_on_arrays():
    from zswarm.world.core import sensed_arrays, sensed_floats
    rng = np.random.default_rng(11)
    for trial in range(2000):
        n = int(rng.integers(2, SCALAR_UP_TO + 1))
        state = np.column_stack([rng.normal(0, float(rng.choice([0.5, 2.0, 6.0])), (n, 2)),
                                 rng.normal(0, 1, (n, 3))])
        sense = float(rng.choice([0.5, 2.0, 4.0]))
        if trial % 7 == 0:                  # a robot exactly at the sensor's reach
            state[1, :2] = state[0, :2] + (sense, 0.0)
        assert sensed_floats(state.tolist(), sense) == sensed_arrays(state, sense), trial
