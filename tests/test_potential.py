import math

import numpy as np
import pytest
import reference_field as ref

from zswarm.agents import potential as pot
from zswarm.protocol.config import Gains, Obstacle, with_defaults

GAINS = with_defaults(Gains, pair_k=1.3, safety_k=0.7, safety_distance_m=1.0, target_k=1.0,
                      target_soft_m=2.0, obstacle_k=4.0, obstacle_influence_m=1.5,
                      obstacle_swirl=0.0, occlusion_m=0.0)   # the two parts that are no gradient


@pytest.mark.parametrize("k", [0.5, 1.0, 2.0, 7.5])
def test_pair_potential_minimum_is_zero_at_q0(k):
    q = np.linspace(-3, 3, 6001)
    v = pot.pair_potential(q, k)
    assert abs(float(pot.pair_potential(0.0, k))) < 1e-15
    assert q[np.argmin(v)] == pytest.approx(0.0, abs=1e-9)
    assert np.all(v >= -1e-15)
    # the printed eq. (6) has the same shape but its minimum is 1 - K
    assert float(pot.pair_potential_printed(0.0, k)) == pytest.approx(1.0 - k)


def test_pair_force_attracts_beyond_d_and_repels_inside():
    ri, d = np.array([0.0, 0.0]), 3.0
    far = ref.pair_force(ri, [4.0, 0.0], d)
    near = ref.pair_force(ri, [2.0, 0.0], d)
    assert far[0] > 0 and abs(far[1]) < 1e-15       # toward j
    assert near[0] < 0                               # away from j
    assert np.allclose(ref.pair_force(ri, [3.0, 0.0], d), 0.0)
    assert far[0] == pytest.approx(math.asinh(1.0))


def num_grad(f, x, h=1e-6):
    x = np.asarray(x, dtype=float)
    g = np.zeros_like(x)
    for i in range(len(x)):
        e = np.zeros_like(x)
        e[i] = h
        g[i] = (f(x + e) - f(x - e)) / (2 * h)
    return g


@pytest.mark.parametrize("rj", [[4.0, 1.0], [1.0, -0.5], [-2.5, 2.5]])
def test_pair_force_is_minus_gradient(rj):
    d, k = 3.0, 1.3
    f = ref.pair_force([0.2, 0.1], rj, d, k)
    grad = num_grad(lambda r: float(pot.pair_potential(np.linalg.norm(r - rj) - d, k)), [0.2, 0.1])
    assert np.allclose(f, -grad, atol=1e-6)


@pytest.mark.parametrize("r", [[7.0, 11.3], [8.9, 9.4], [7.2, 10.05]])
def test_obstacle_force_is_minus_gradient_and_zero_outside(r):
    args = ([7.0, 9.0], 1.0, 0.2, 4.0, 1.5)
    f = ref.obstacle_force(r, *args)
    grad = num_grad(lambda x: pot.obstacle_potential(x, *args), r)
    assert np.allclose(f, -grad, atol=1e-5)
    assert np.all(ref.obstacle_force([7.0, 11.75], *args) == 0.0)   # gap 1.55 > 1.5
    assert pot.obstacle_potential([7.0, 11.75], *args) == 0.0


def test_target_force_is_bounded():
    for dist in (0.1, 1.0, 10.0, 1e4):
        f = ref.target_force([dist, 0.0], [0.0, 0.0], 1.0, 2.0)
        assert np.linalg.norm(f) < 1.0 and f[0] < 0


def test_total_force_is_minus_gradient_of_total_potential():
    """Every term (pairs, safety, target at the centroid, obstacles) is a gradient field:
    F_i = -dU/dr_i with U the potential part of eq. (12), each pair counted once."""
    positions = {1: [0.3, 0.2], 2: [2.1, 2.4], 3: [2.6, -0.4]}
    edges = [(1, 2, 3.0), (1, 3, 3.0), (2, 3, 3.0)]
    target, obstacles = (25.0, 20.0), (Obstacle(center_m=(1.0, 3.2), radius_m=0.5),)
    for rid in positions:
        others = {j: np.array(p) for j, p in positions.items() if j != rid}
        desired = {j: 3.0 for j in others}
        f = ref.total_force(positions[rid], others, desired, target=target, obstacles=obstacles,
                            gains=GAINS, robot_radius_m=0.2)

        def energy(x, rid=rid):
            pos = dict(positions)
            pos[rid] = x
            return pot.potential_energy(pos, edges, target=target, obstacles=obstacles,
                                        gains=GAINS, robot_radius_m=0.2)
        assert np.allclose(f, -num_grad(energy, positions[rid]), atol=1e-5)


DISC = Obstacle(center_m=(0.0, 0.0), radius_m=1.0)


def test_an_edge_is_let_go_where_an_obstacle_cuts_its_line_of_sight():
    def w(a, b):
        return ref.sight_weight(*a, *b, (DISC,), 0.2, 1.0)
    assert w((-3.0, 0.0), (3.0, 0.0)) == 0.0                 # straight through the disc
    assert w((-3.0, 3.0), (3.0, 3.0)) == 1.0                 # clear by 1.8 m > 1.0 m
    part = w((-3.0, 1.7), (3.0, 1.7))                        # clear by 0.5 m: in between
    assert 0.0 < part < 1.0 and part == pytest.approx(0.5)   # smoothstep(0.5)
    assert w((3.0, 1.7), (-3.0, 1.7)) == part                # both ends weaken it alike
    assert w((-3.5, 0.5), (-2.5, 0.5)) == 1.0                # before the disc, not across it
    many = [w((-3.0, y), (3.0, y)) for y in np.linspace(1.2, 2.2, 21)]
    assert all(a <= b for a, b in zip(many, many[1:], strict=False))       # no jump as the edge clears


def test_the_swirl_turns_a_robot_around_the_obstacle_on_its_own_side():
    gains = with_defaults(Gains, obstacle_swirl=1.0, target_k=0.0)
    straight = with_defaults(Gains, target_k=0.0, obstacle_swirl=0.0)
    target = (10.0, 0.0)

    def force(x, y, g=gains):
        return ref.total_force((x, y), {}, {}, target=target, obstacles=(DISC,), gains=g,
                               robot_radius_m=0.2)
    assert force(-1.8, 0.3)[1] > 0 and force(-1.8, -0.3)[1] < 0   # in front: left goes left
    assert force(-1.8, 0.0)[1] > 0                                 # on the line: the left
    assert force(1.8, 0.3)[1] < 0 and force(1.8, -0.3)[1] > 0     # behind: back to the line
    push, turned = force(-1.8, 0.3, straight), force(-1.8, 0.3)
    assert np.dot(turned - push, push) == pytest.approx(0.0, abs=1e-12)   # along the surface
    assert np.linalg.norm(turned - push) == pytest.approx(np.linalg.norm(push))
    assert np.array_equal(force(-5.0, 0.3), np.zeros(2))                 # outside: nothing


def test_obstacles_too_close_to_pass_between_swirl_the_same_way_round():
    """Two discs 0.3 m apart (no robot passes between them): each disc's own swirl turns a
    robot in the pocket in front of the gap toward the other disc, which holds it in the
    pocket's middle. Turned about their cluster's centre, both send it the same
    way round."""
    pair = (Obstacle(center_m=(5.0, 1.65), radius_m=1.5), Obstacle(center_m=(5.0, -1.65), radius_m=1.5))
    gains = with_defaults(Gains, obstacle_swirl=1.0, target_k=0.0, obstacle_influence_m=2.0)
    about = pot.swirl_centres(pair, passage_m=1.0)
    assert about == ((5.0, 0.0), (5.0, 0.0))
    assert pot.swirl_centres(pair, passage_m=0.2) == ((5.0, 1.65), (5.0, -1.65))   # passable

    def force(y, swirl_about=()):
        return ref.total_force((3.2, y), {}, {}, target=(20.0, 0.0), obstacles=pair, gains=gains,
                               robot_radius_m=0.2, swirl_about=swirl_about)
    assert force(0.3)[1] < -0.5 and force(-0.3)[1] > 0.5          # each disc's own: held in the middle
    assert force(0.3, about)[1] > 0.5 and force(-0.3, about)[1] < -0.5   # the cluster's: out round its side
