"""``safety.trust = "resilient"``: W-MSR trimming (zswarm.agents.wmsr) over a (2F + 1)-robust
formation graph (zswarm.protocol.graphs). Each assumption of the guarantee has its test:
the trimming's bound (a kept value lies within the honest values' range and 0, whatever F of
them are), the graph's robustness (checked by the definition), the law's force inside the
bound the trimming gives, and the refusals of what breaks them. Then two liars in swarm_20,
through real processes."""
import dataclasses
import math
import os
import random

import pytest

from tests.conftest import SCENARIOS, load_summary, zswarm
from zswarm import centralized
from zswarm.agents import force_rate, wmsr
from zswarm.agents.laws import Setup
from zswarm.protocol import formation, graphs
from zswarm.protocol import scenario as scn
from zswarm.protocol.config import robot_config

RESILIENT = ['safety.trust="resilient"', "safety.trust_f=2"]


@pytest.mark.parametrize("f", [1, 2, 3])
def test_every_kept_value_lies_within_the_honest_values_and_zero_whatever_f_of_them_are(f):
    rnd = random.Random(f)
    for _ in range(2000):
        n = rnd.randint(2 * f + 1, 12)
        honest = [rnd.gauss(0.0, 1.0) for _ in range(n - f)]
        liars = [rnd.choice((1e6, -1e6, rnd.uniform(-50, 50), 0.0)) for _ in range(rnd.randint(0, f))]
        values = honest + liars
        order = list(range(len(values)))
        rnd.shuffle(order)
        shuffled = [values[i] for i in order]
        keep = wmsr.kept(shuffled, f)
        lo, hi = min(0.0, *honest), max(0.0, *honest)
        assert all(lo <= v <= hi for v, k in zip(shuffled, keep, strict=True) if k)
        dropped = [v for v, k in zip(shuffled, keep, strict=True) if not k]
        assert sum(v > 0 for v in dropped) <= f and sum(v < 0 for v in dropped) <= f


def test_the_trim_drops_exactly_the_f_most_extreme_on_each_side_and_nothing_with_f_0():
    values = [0.5, -3.0, 2.0, 0.0, -0.1, 9.0, -2.0]
    assert wmsr.kept(values, 2) == [True, False, False, True, True, False, False]
    assert wmsr.kept(values, 0) == [True] * len(values)
    assert wmsr.kept([1.0, 1.0, 1.0], 2) == [False, False, True]      # ties: in the order given


@pytest.mark.parametrize("seed", range(4))
def test_the_robust_construction_is_r_robust_by_the_definition(seed):
    rnd = random.Random(seed)
    for n in range(3, 12):
        pts = [(rnd.uniform(0, 8), rnd.uniform(0, 8)) for _ in range(n)]
        for r in range(1, (n + 1) // 2 + 1):
            pairs = sorted(graphs.robust_pairs(pts, r))
            assert graphs.is_robust(n, pairs, r), (n, r)
        with pytest.raises(ValueError):
            graphs.robust_pairs(pts, (n + 1) // 2 + 1)


def test_the_definition_check_can_fail():
    """A ring is 1-robust and not 2-robust; a complete graph of 2r - 2 robots is not r-robust."""
    ring = [(i, (i + 1) % 6) for i in range(6)]
    assert graphs.is_robust(6, ring, 1) and not graphs.is_robust(6, ring, 2)
    k8 = [(a, b) for a in range(8) for b in range(a + 1, 8)]
    assert graphs.is_robust(8, k8, 4) and not graphs.is_robust(8, k8, 5)


def test_a_resilient_formation_graph_holds_the_rigid_one_and_is_robust():
    """swarm_20 with trust_f = 2: its graph is the rigid one plus a 5-robust one (each robot
    then has 5 neighbours or more); scattered_12's, small enough, is 5-robust by the definition."""
    plain = scn.load(os.path.join(SCENARIOS, "swarm_20.toml"))
    sc = scn.load(os.path.join(SCENARIOS, "swarm_20.toml"), RESILIENT)
    edges = {(a, b) for a, b, _ in formation.edges(sc)}
    assert {(a, b) for a, b, _ in formation.edges(plain)} < edges
    assert min(len(formation.neighbours(sc, r["id"])) for r in sc["robots"]) >= 5
    small = scn.load(os.path.join(SCENARIOS, "scattered_12.toml"), [*RESILIENT, 'formation.assign="optimal"'])
    ids = sorted(r["id"] for r in small["robots"])
    index = {rid: k for k, rid in enumerate(ids)}
    pairs = [(index[a], index[b]) for a, b, _ in formation.edges(small)]
    assert graphs.is_robust(len(ids), pairs, 5)


def _units_bound(setup, own, vown, others, vel):
    """The range of the honest neighbours' contributions on each axis, and 0."""
    plain = dataclasses.replace(setup, trim_f=0)
    lo, hi = [0.0, 0.0], [0.0, 0.0]
    for j, r in others.items():
        (fx, fy), _ = force_rate.force_and_rate(plain, own, vown, {j: r}, vel, use_target=False)
        for a, v in enumerate((fx, fy)):
            lo[a], hi[a] = min(lo[a], v), max(hi[a], v)
    return lo, hi


def _setup(sc, rid):
    setup = Setup.of(robot_config(sc, rid))
    setup.gains = dataclasses.replace(setup.gains, area_k=0.0)    # a unit per neighbour
    setup.set_obstacles(())
    return setup


def test_the_trimmed_force_stays_inside_the_bound_two_liars_cannot_break():
    """Robot 8 of swarm_20 among its neighbours near their slots, two of them claiming
    anything: on each axis its force (no target, no obstacle: the neighbours' part alone)
    lies within n times the honest contributions' range and 0. Untrimmed, the same liars
    break that bound."""
    sc = scn.load(os.path.join(SCENARIOS, "swarm_20.toml"), RESILIENT)
    setup = _setup(sc, 8)
    slots = formation.slots(sc)
    rnd = random.Random(7)
    broken = 0
    for _ in range(300):
        jitter = {j: (slots[j][0] + rnd.gauss(0, 0.4), slots[j][1] + rnd.gauss(0, 0.4))
                  for j in setup.desired}
        vel = {j: (rnd.uniform(-1, 1), rnd.uniform(-1, 1)) for j in setup.desired}
        own, vown = slots[8], (0.3, 0.0)
        liars = rnd.sample(sorted(setup.desired), 2)
        honest = {j: p for j, p in jitter.items() if j not in liars}
        lo, hi = _units_bound(setup, own, vown, honest, vel)
        claims = dict(jitter)
        for j in liars:
            claims[j] = (own[0] + rnd.uniform(-30, 30), own[1] + rnd.uniform(-30, 30))
        n = len(claims)
        (fx, fy), _ = force_rate.force_and_rate(setup, own, vown, claims, vel, use_target=False)
        for a, v in enumerate((fx, fy)):
            assert n * lo[a] - 1e-9 <= v <= n * hi[a] + 1e-9
        (ux, uy), _ = force_rate.force_and_rate(dataclasses.replace(setup, trim_f=0), own, vown, claims,
                                                vel, use_target=False)
        broken += not all(n * lo[a] <= v <= n * hi[a] for a, v in enumerate((ux, uy)))
    assert broken > 30


def test_the_trimmed_force_rate_is_its_derivative():
    """F' of the trimmed force against a fine central difference along the velocities (the
    kept set does not change within 1e-6 s in any sample drawn)."""
    sc = scn.load(os.path.join(SCENARIOS, "swarm_20.toml"), RESILIENT)
    setup = Setup.of(robot_config(sc, 8))          # triangles, obstacles and target kept
    slots = formation.slots(sc)
    rnd = random.Random(3)
    h = 1e-6
    for _ in range(200):
        pos = {j: (slots[j][0] + rnd.gauss(0, 0.5), slots[j][1] + rnd.gauss(0, 0.5)) for j in setup.desired}
        vel = {j: (rnd.uniform(-1, 1), rnd.uniform(-1, 1)) for j in setup.desired}
        own, vown = (slots[8][0] + rnd.gauss(0, 0.3), slots[8][1]), (rnd.uniform(-1, 1), rnd.uniform(-1, 1))

        def at(t, pos=pos, vel=vel, own=own, vown=vown):
            moved = {j: (p[0] + t * vel[j][0], p[1] + t * vel[j][1]) for j, p in pos.items()}
            return force_rate.force_and_rate(setup, (own[0] + t * vown[0], own[1] + t * vown[1]),
                                             vown, moved, vel)[0]
        _, (dfx, dfy) = force_rate.force_and_rate(setup, own, vown, pos, vel)
        (ax, ay), (bx, by) = at(h), at(-h)
        assert math.isclose((ax - bx) / (2 * h), dfx, rel_tol=1e-4, abs_tol=1e-4)
        assert math.isclose((ay - by) / (2 * h), dfy, rel_tol=1e-4, abs_tol=1e-4)


@pytest.mark.parametrize(("scenario", "sets", "said"), [
    ("paper_leader_follower.toml", [], "safety.trust: 'resilient' trims the potential law's"),
    ("swarm_20.toml", ['formation.assign="ids"'], "safety.trust: 'resilient' needs formation.assign"),
    ("swarm_10.toml", ["safety.trust_f=3"], "safety.trust_f: 3 needs a 7-robust formation graph"),
    ("swarm_20.toml", ["robot.sensing_radius_m=0"], "safety.trust: 'resilient' drops a robot caught"),
])
def test_what_breaks_the_guarantee_is_refused_in_one_line(scenario, sets, said):
    with pytest.raises(scn.ScenarioError) as err:
        scn.load(os.path.join(SCENARIOS, scenario), ['safety.trust="resilient"', *sets])
    assert str(err.value).startswith(said), str(err.value)
    assert "\n" not in str(err.value)


TWO_LIARS = ('attacks=[{robot=8, kind="offset", start_s=5.0, offset_m=[3.0, 0.0]}, '
             '{robot=13, kind="drift", start_s=5.0, drift_mps=[0.0, 0.3]}]')
NEARER = "target.position_m=[14, 12]"      # a shorter route (the suite's time)


@pytest.mark.slow
def test_two_liars_in_swarm_20_the_honest_robots_arrive_without_a_contact(tmp_path):
    """swarm_20 through real processes, robots 8 and 13 lying from 5 s (an offset and a
    drift), ``"resilient"`` with trust_f = 2: arrived, no contact, no false alarm, and the
    run equals the in-process one byte for byte."""
    out = str(tmp_path / "two")
    proc = zswarm("run", os.path.join(SCENARIOS, "swarm_20.toml"), "--out", out, "--no-figures",
                  "--no-mcap", "--no-replay", "--set", TWO_LIARS, "--set", NEARER,
                  *[a for s in RESILIENT for a in ("--set", s)], timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    s = load_summary(out)
    assert s["status"] == "arrived" and s["collisions"] == [], s["status"]
    assert s["false_alarms"] == {}
    assert all(a["honest_closest_clearance_m"] > 0 for a in s["attacks"])
    ref = str(tmp_path / "ref")
    os.makedirs(ref)
    centralized.write_run(scn.load(os.path.join(out, "scenario.toml")), ref)
    with open(os.path.join(out, "trajectory.csv"), "rb") as a, \
            open(os.path.join(ref, "trajectory.csv"), "rb") as b:
        assert a.read() == b.read()


def test_under_resilient_the_centroid_reads_no_claim_even_knowing_every_robot():
    """The target's pull is untrimmed, so its centroid must come from the robot's own slot:
    a claim moved 5 m leaves it where it was, though the robot knows every robot (without
    the trim the mean of all would move by 5 m / N)."""
    sc = scn.load(os.path.join(SCENARIOS, "swarm_20.toml"), RESILIENT)
    setup = Setup.of(robot_config(sc, 8))
    slots = formation.slots(sc)
    others = {j: p for j, p in slots.items() if j != 8}
    assert len(others) + 1 == setup.n_robots
    still = {j: (0.0, 0.0) for j in others}
    before = force_rate.centroid_and_rate(setup, slots[8], (0.0, 0.0), others, still)
    moved = {**others, 13: (others[13][0] + 5.0, others[13][1])}
    assert force_rate.centroid_and_rate(setup, slots[8], (0.0, 0.0), moved, still) == before
    plain = dataclasses.replace(setup, trim_f=0)
    a = force_rate.centroid_and_rate(plain, slots[8], (0.0, 0.0), others, still)
    b = force_rate.centroid_and_rate(plain, slots[8], (0.0, 0.0), moved, still)
    assert b[0] - a[0] == pytest.approx(5.0 / setup.n_robots)
