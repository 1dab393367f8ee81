"""F and F' in one pass (zswarm.agents.force_rate): F is total_force's to the bit, and F'
is total_force's rate along the robots' velocities, as a fine central difference gives it,
for every term: pairs, areas, safety (with a robot only the range sensor sees), the
target at the centroid a robot estimates (the mean of all, its own slot's under a fixed
slot frame, the slot-aligned patch by Kabsch), obstacles with their swirl (about a
cluster's centre where two are too close to pass between), and edges an obstacle
occludes."""
import dataclasses
import math
import random

import pytest
import reference_field as ref
from conftest import SCENARIOS

from zswarm.agents import potential as pot
from zswarm.agents.laws import Kin, Observation, Setup, centroid_estimate, force_and_rate
from zswarm.protocol import graphs
from zswarm.protocol import scenario as scn
from zswarm.protocol.config import robot_config


def central_difference(obs: Observation, setup: Setup, h: float):
    """total_force along the velocities, differenced at +-h (what the law did before)."""
    own = obs.own
    vx, vy = own.velocity

    near = {j: k.xy for j, k in obs.near.items()}

    def at(s):
        others = {j: (k.x_m + k.velocity[0] * s, k.y_m + k.velocity[1] * s)
                  for j, k in obs.neighbours.items()}
        return ref.total_force((own.x_m + vx * s, own.y_m + vy * s), others, setup.desired,
                               target=setup.target, obstacles=setup.obstacles, gains=setup.gains,
                               robot_radius_m=setup.robot_radius_m, near=near,
                               centroid_of=lambda o, oth: centroid_estimate(setup, o, oth),
                               triangles=setup.triangles, swirl_about=setup.swirl_about)
    return at(0.0), (at(h) - at(-h)) / (2 * h)


def jittered(setup: Setup, sc: dict, rnd: random.Random, spread_m: float) -> Observation:
    """The robot and the robots it knows near their slots' layout around a point of the
    route, moved at random, with random headings and speeds."""
    starts = {r["id"]: r["start_m"] for r in sc["robots"]}
    base = (rnd.uniform(2, 20), rnd.uniform(0, 12))
    first = starts[setup.robot_id]

    def kin(rid):
        sx, sy = starts[rid]
        return Kin(x_m=base[0] + sx - first[0] + rnd.gauss(0, spread_m),
                   y_m=base[1] + sy - first[1] + rnd.gauss(0, spread_m),
                   theta_rad=rnd.uniform(-math.pi, math.pi), v_mps=rnd.uniform(-0.5, 1.5),
                   omega_radps=0.0)
    return Observation(robot_id=setup.robot_id, tick=0, t_s=0.0, dt_s=0.05,
                       own=kin(setup.robot_id), neighbours={j: kin(j) for j in setup.desired})


CLUSTER = ("obstacles=[{center_m=[7.0,9.0],radius_m=1.0},{center_m=[9.3,9.0],radius_m=1.0},"
           "{center_m=[12.0,5.0],radius_m=1.5}]")
CASES = [("paper_potential.toml", [], 1), ("swarm_30_obstacle.toml", [], 12),
         ("swarm_30_obstacle.toml", [], 1),
         ("swarm_30_obstacle.toml", ['formation.assign="ids"'], 12),
         ("paper_potential.toml", ['formation.reflection="forbid"', "gains.obstacle_swirl=1.0",
                                   "gains.occlusion_m=1.0", CLUSTER], 3),
         ("paper_potential.toml", ['formation.reflection="forbid"', "gains.safety_k=1.0",
                                   "gains.safety_distance_m=3.5", "gains.obstacle_swirl=0.5",
                                   "gains.occlusion_m=1.0",
                                   "obstacles=[{center_m=[7.0,9.0],radius_m=1.0},"
                                   "{center_m=[12.0,6.0],radius_m=1.5}]"], 2)]


@pytest.mark.parametrize("name,sets,rid", CASES)
def test_the_rate_is_the_fields_derivative_along_the_velocities(name, sets, rid):
    sc = scn.load(f"{SCENARIOS}/{name}", sets)
    setup = Setup.of(robot_config(sc, rid))
    rnd = random.Random(rid)
    checked = 0
    for _ in range(60):
        obs = jittered(setup, sc, rnd, spread_m=0.8)
        obs = dataclasses.replace(obs, near={999: Kin.of_row(
            (obs.own.x_m + rnd.uniform(-1, 1), obs.own.y_m + rnd.uniform(-1, 1), 0.0, 0.0, 0.0))})
        found = {}
        force, rate = force_and_rate(obs, setup, centroids=found)
        f0, expected = central_difference(obs, setup, 1e-6)
        assert force == (f0[0], f0[1])                     # bit for bit
        if found:
            own = obs.own.xy
            held = {j: k.xy for j, k in obs.neighbours.items()}
            assert found["centroid"] == centroid_estimate(setup, own, held)
        scale = max(1.0, math.hypot(*expected))
        assert math.hypot(rate[0] - expected[0], rate[1] - expected[1]) < 1e-4 * scale, (rate, expected)
        checked += 1
    assert checked == 60


def test_the_terms_are_all_exercised():
    """The configurations of the cases above reach each term: the occluded edges, the
    patch's centroid by its own slot and by Kabsch, the sensed robot, the swirl about a
    cluster's centre (else the test proves little)."""
    sc = scn.load(f"{SCENARIOS}/{CASES[5][0]}", CASES[5][1])
    setup = Setup.of(robot_config(sc, 2))
    assert setup.triangles and setup.gains.occlusion_m > 0 and setup.gains.obstacle_swirl > 0
    big = scn.load(f"{SCENARIOS}/swarm_30_obstacle.toml")
    patch = Setup.of(robot_config(big, 12))
    assert len(patch.desired) + 1 < patch.n_robots             # a patch
    assert patch.frame_heading_rad is not None                 # centroid by its own slot
    kabsch = Setup.of(robot_config(scn.load(f"{SCENARIOS}/{CASES[3][0]}", CASES[3][1]), 12))
    assert kabsch.frame_heading_rad is None                    # by the patch's alignment
    assert patch.gains.occlusion_m > 0
    cl = Setup.of(robot_config(scn.load(f"{SCENARIOS}/{CASES[4][0]}", CASES[4][1]), 3))
    assert cl.swirl_about[0] == cl.swirl_about[1] != cl.obstacles[0].center_m   # a cluster


def potential_share(obs: Observation, setup: Setup) -> float:
    """The potential part of a robot's share of W (eq. 12), term by term from
    zswarm.agents.potential's functions (what the law computed apart before the force pass
    took it over)."""
    g, own, nb = setup.gains, obs.own.xy, obs.neighbours
    share = 0.0
    for j, d in setup.desired.items():
        if j in nb:
            q = math.dist(own, nb[j].xy) - d
            share += 0.5 * g.pair_k * (q * math.asinh(q) - math.sqrt(q * q + 1.0) + 1.0)
    for j, kk, a_star, scale in setup.triangles if g.area_k > 0 else ():
        if j in nb and kk in nb:
            share += pot.area_potential(graphs.signed_area(own, nb[j].xy, nb[kk].xy),
                                        a_star, scale, g.area_k) / 3.0
    if g.safety_k > 0:
        for kin in nb.values():
            share += 0.5 * pot.safety_potential(own, kin.xy, g.safety_k, g.safety_distance_m)
    if g.target_k > 0:
        cx, cy = centroid_estimate(setup, own, {j: kin.xy for j, kin in nb.items()})
        dx, dy = cx - setup.target[0], cy - setup.target[1]
        share += g.target_k * (math.sqrt(dx * dx + dy * dy + g.target_soft_m ** 2) - g.target_soft_m)
    for o in setup.obstacles:
        gap = math.dist(own, o.center_m) - o.radius_m - setup.robot_radius_m
        share += pot.cubic_repulsion(gap, g.obstacle_influence_m, g.obstacle_k)[0]
    return share


@pytest.mark.parametrize("name,sets,rid", CASES)
def test_the_pass_finds_the_robots_potential_share_of_w(name, sets, rid):
    """The share of W the force pass gives the law is the potential functions' sum, bit for
    bit, robots the sensor alone sees left out; near robots, overlaps and far ones alike."""
    sc = scn.load(f"{SCENARIOS}/{name}", sets)
    setup = Setup.of(robot_config(sc, rid))
    rnd = random.Random(100 + rid)
    reached = 0
    for trial in range(80):
        obs = jittered(setup, sc, rnd, spread_m=0.3 if trial % 2 else 2.0)
        obs = dataclasses.replace(obs, near={999: Kin.of_row(
            (obs.own.x_m + rnd.uniform(-1, 1), obs.own.y_m + rnd.uniform(-1, 1), 0.0, 0.0, 0.0))})
        found = {}
        force_and_rate(obs, setup, centroids=found)
        want = potential_share(obs, setup)
        assert found["potential"] == want, (trial, found["potential"], want)
        reached += want > 0
    assert reached == 80


def _follower_field(setup: Setup, slot, own: Kin, others: dict) -> tuple:
    """The follower's field as the combined law once computed it, term by term from
    zswarm.agents.potential's functions (its reference point pulled to its slot, safety,
    obstacles without swirl)."""
    import numpy as np
    g = setup.gains
    force = np.zeros(2)
    lead = others.get(slot.leader)
    if lead is not None:
        sx = lead.x_m + slot.l_m * math.cos(lead.theta_rad + slot.phi_rad)
        sy = lead.y_m + slot.l_m * math.sin(lead.theta_rad + slot.phi_rad)
        point = (own.x_m + g.lphi_d_m * math.cos(own.theta_rad),
                 own.y_m + g.lphi_d_m * math.sin(own.theta_rad))
        force += ref.pair_force(point, (sx, sy), 0.0, g.pair_k)
    for k in others.values():
        force += ref.safety_force(own.xy, k.xy, g.safety_k, g.safety_distance_m)
    for o in setup.obstacles:
        force += ref.obstacle_force(own.xy, o.center_m, o.radius_m, setup.robot_radius_m,
                                    g.obstacle_k, g.obstacle_influence_m)
    return force


def _on_arcs(obs: Observation, rnd: random.Random) -> Observation:
    """The same robots turning: every one at a random omega."""
    from dataclasses import replace

    def turning(k):
        return Kin(x_m=k.x_m, y_m=k.y_m, theta_rad=k.theta_rad, v_mps=k.v_mps,
                   omega_radps=rnd.uniform(-1.5, 1.5))
    return replace(obs, own=turning(obs.own), neighbours={j: turning(k) for j, k in obs.neighbours.items()})


@pytest.mark.parametrize("seed", [1, 2])
def test_the_leader_follower_fields_rates_are_their_derivatives_along_the_arcs(seed):
    """The leader's field (target at its own position, obstacles with swirl) and a
    follower's (its reference point to its slot behind a turning leader, safety, obstacles):
    F equals the field as the laws once computed it with zswarm.agents.potential, and F' a
    fine central difference of it along every robot's arc (not only its velocity: the
    slot turns with the leader's heading, the reference point with the follower's)."""
    from zswarm.agents import force_rate
    from zswarm.agents.laws import advance
    sc = scn.load(f"{SCENARIOS}/paper_leader_follower.toml", ["gains.obstacle_swirl=1.0"])
    rnd = random.Random(seed)
    h = 1e-6
    leader, follower = (Setup.of(robot_config(sc, r)) for r in (1, 2))
    slot = follower.follower
    assert slot is not None and slot.leader == 1 and leader.gains.obstacle_swirl > 0
    near = 0
    for _ in range(60):
        obs = _on_arcs(jittered(follower, sc, rnd, 0.6), rnd)
        own = obs.own
        others = {j: k for j, k in obs.neighbours.items()}
        others[1] = Kin(x_m=own.x_m + rnd.uniform(-3, 3), y_m=own.y_m + rnd.uniform(-3, 3),
                        theta_rad=rnd.uniform(-math.pi, math.pi), v_mps=rnd.uniform(0, 1.5),
                        omega_radps=rnd.uniform(-1.5, 1.5))

        def follower_at(s, own=own, others=others):
            return _follower_field(follower, slot, advance(own, s),
                                   {j: advance(k, s) for j, k in others.items()})
        f, rate = force_rate.follower_force_and_rate(
            follower, (own.x_m, own.y_m, own.theta_rad, own.v_mps, own.omega_radps),
            tuple(getattr(others[1], a) for a in ("x_m", "y_m", "theta_rad", "v_mps", "omega_radps")),
            slot.l_m, slot.phi_rad, {j: k.xy for j, k in others.items()},
            {j: k.velocity for j, k in others.items()})
        want = follower_at(0.0)
        assert math.hypot(f[0] - want[0], f[1] - want[1]) < 1e-12 * max(1.0, math.hypot(*want))
        diff = (follower_at(h) - follower_at(-h)) / (2 * h)
        assert math.hypot(rate[0] - diff[0], rate[1] - diff[1]) < 1e-4 * max(1.0, math.hypot(*diff))

        def leader_at(s, own=own):
            k = advance(own, s)
            return ref.total_force(k.xy, {}, {}, target=leader.target, obstacles=leader.obstacles,
                                   gains=leader.gains, robot_radius_m=leader.robot_radius_m,
                                   swirl_about=leader.swirl_about, use_target=True)
        f, rate = force_rate.leader_force_and_rate(leader, own.xy, own.velocity)
        want = leader_at(0.0)
        assert math.hypot(f[0] - want[0], f[1] - want[1]) < 1e-12 * max(1.0, math.hypot(*want))
        diff = (leader_at(h) - leader_at(-h)) / (2 * h)
        assert math.hypot(rate[0] - diff[0], rate[1] - diff[1]) < 1e-4 * max(1.0, math.hypot(*diff))
        gap = pot.obstacle_gap(own.xy, leader.obstacles, leader.robot_radius_m)
        near += gap < leader.gains.obstacle_influence_m
    assert near >= 5          # the obstacles' terms are exercised, not only the pulls
