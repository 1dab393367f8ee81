"""No mirror images: five robots from scattered starts reach their slots, not the slots'
reflection (the area term of formation.reflection = "forbid"), where distances alone
reach the mirror image from some starts; the area term is a gradient like every other force."""
import math
import random

import pytest
import reference_field as ref
from conftest import SCENARIOS

from zswarm import centralized
from zswarm.agents import potential as pot
from zswarm.protocol import formation, graphs
from zswarm.protocol import scenario as scn
from zswarm.protocol.config import Gains, with_defaults

PAPER = f"{SCENARIOS}/paper_potential.toml"


def scattered(seed: int, reflection: str, n: int = 5) -> dict:
    rnd = random.Random(seed)
    pts = []
    while len(pts) < n:
        p = (rnd.uniform(-6, 4), rnd.uniform(-6, 4))
        if all(math.dist(p, q) > 1.0 for q in pts) and math.dist(p, (7, 9)) > 2:
            pts.append(p)
    robots = ",".join(f"{{id={i + 1},start_m=[{x:.3f},{y:.3f}],heading_rad={rnd.uniform(-3, 3):.3f}}}"
                      for i, (x, y) in enumerate(pts))
    return scn.load(PAPER, [f"robots=[{robots}]", "formation.side_m=2.5", "max_time_s=100",
                            f'formation.reflection="{reflection}"',
                            "obstacles=[{center_m=[7.0,9.0],radius_m=1.0},{center_m=[15.0,12.0],radius_m=1.0}]"])


@pytest.fixture(scope="module")
def runs():
    out = {}
    for seed in (1, 4, 6, 8):            # 1, 4 and 6 reach the mirror image on distances alone
        for reflection in ("allow", "forbid"):
            world, _ = centralized.run(scattered(seed, reflection))
            out[seed, reflection] = world.metrics()
    return out


def test_distances_alone_reach_the_mirror_image_from_some_starts(runs):
    mirrored = [s for s in (1, 4, 6, 8) if runs[s, "allow"]["mirror_shape_error_final_m"] < 0.2]
    assert mirrored == [1, 4, 6]
    for s in mirrored:                   # a perfect-looking formation: every edge exact
        assert runs[s, "allow"]["formation_error_final_m"] < 0.01
        assert runs[s, "allow"]["shape_error_final_m"] > 3.0


def test_the_area_term_reaches_the_slots_themselves(runs):
    for s in (1, 4, 6, 8):
        m = runs[s, "forbid"]
        assert m["arrived"] and m["shape_error_final_m"] <= 0.2, (s, m["shape_error_final_m"])
        assert m["mirror_shape_error_final_m"] > 3.0


def test_the_area_force_is_minus_the_gradient_of_its_potential():
    g = with_defaults(Gains, pair_k=0.0, area_k=1.3, target_k=0.0, obstacle_k=0.0)
    pos = {1: (0.3, -1.2), 2: (2.1, 0.4), 3: (-0.7, 1.9)}
    tris = ((1, 2, 3, 2.0, 4.0),)

    def energy(p):
        return pot.potential_energy(p, [], target=(0, 0), obstacles=(), gains=g,
                                    robot_radius_m=0.2, triangles=tris)
    for i, (j, k) in ((1, (2, 3)), (2, (3, 1)), (3, (1, 2))):
        f = ref.total_force(pos[i], {r: pos[r] for r in pos if r != i}, {}, target=(0, 0),
                            obstacles=(), gains=g, robot_radius_m=0.2, use_target=False,
                            triangles=((j, k, 2.0, 4.0),))
        for d in range(2):
            plus, minus = dict(pos), dict(pos)
            plus[i] = tuple(v + (1e-6 if e == d else 0) for e, v in enumerate(pos[i]))
            minus[i] = tuple(v - (1e-6 if e == d else 0) for e, v in enumerate(pos[i]))
            assert f[d] == pytest.approx(-(energy(plus) - energy(minus)) / 2e-6, rel=1e-6)


def test_triangles_every_robot_holds_and_the_paper_keeps_distances_only():
    sc = scn.load(f"{SCENARIOS}/swarm_30.toml")
    tris = formation.area_triangles(sc)
    held = [r for t in tris for r in t[:3]]
    assert set(held) == set(scn.robot_ids(sc))
    # the cap, or one more where a robot the greedy pass left out found no triangle with room
    assert max(held.count(r) for r in set(held)) <= graphs.TRIANGLES_PER_ROBOT + 1
    assert formation.area_triangles(scn.load(PAPER)) == ()          # reflection = "allow"
    slots = formation.slots(sc)
    for a, b, c, area, scale in tris:               # each robot's turn keeps the signed area
        assert (c, a, area, scale) in formation.triangles(sc, b)
        assert (a, b, area, scale) in formation.triangles(sc, c)
        assert graphs.signed_area(slots[b], slots[c], slots[a]) == pytest.approx(area)


def test_the_cli_says_mirror_image_for_the_papers_triangle(paper_potential_run):
    """The paper's law (reflection "allow") brings its triangle home as the mirror image of
    our slot order: every edge exact, and the summary says so instead of hiding it."""
    proc, out = paper_potential_run
    from conftest import load_summary
    s = load_summary(out)
    assert s["formation_error_final_m"] < 0.01 and s["reflection"] == "allow"
    assert s["mirror_shape_error_final_m"] < 0.01 < 3.0 < s["shape_error_final_m"]
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("shape:"))
    assert line.startswith("shape: the mirror image of the slot order (within ")
    assert 'which distances alone allow; formation.reflection = "allow" as in the paper' in line


def test_through_real_processes_too(runs, tmp_path):
    """Seed 1 (a mirror image on distances alone) through a world and five robot processes:
    the slots themselves, and the in-process reference's numbers."""
    import zswarm
    run = zswarm.run(scattered(1, "forbid"), tmp_path / "real")
    s, ref = run.summary, runs[1, "forbid"]
    assert run.status == "arrived" and s["shape_error_final_m"] <= 0.2
    assert s["mirror_shape_error_final_m"] > 3.0
    for key in ("arrival_time_s", "shape_error_final_m", "formation_error_final_m"):
        assert s[key] == ref[key], key
