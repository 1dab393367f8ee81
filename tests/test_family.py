"""Formations nobody tuned: `zswarm family` end to end, and a scattered 12-robot formation
around an obstacle through real processes."""
import json
import os

import pytest

from tests.conftest import SCENARIOS, load_summary, zswarm
from zswarm.experiments import family


def test_members_are_a_pure_function_of_seed_and_index():
    a, b = family.member(5, 3), family.member(5, 3)
    assert a == b and family.member(5, 4) != a
    ids = [r["id"] for r in a["robots"]]
    assert sorted(ids) == list(range(1, len(ids) + 1)) and ids != sorted(ids)   # shuffled
    assert len(a["robots"]) == family.SIZES[3 % len(family.SIZES)]
    assert 0 <= len(a["obstacles"]) <= 3
    draws = [family.member(5, k) for k in range(60)]
    assert {m["formation"]["shape"] for m in draws} == set(family.SHAPES)
    assert min(m["formation"]["side_m"] for m in draws) < 1.2
    assert {len(m["robots"]) for m in draws} == set(family.SIZES) and max(family.SIZES) == 100
    radii = [m["robot"]["radius_m"] for m in draws]
    assert min(radii) >= 0.2 and max(radii) <= 0.3 and max(radii) - min(radii) > 0.05
    offsets = next(m for m in draws if m["formation"]["shape"] == "offsets")
    assert all(len(r["offset_m"]) == 2 for r in offsets["robots"])


@pytest.mark.slow
def test_family_of_four_small_formations(tmp_path):
    """Four 5-robot members of a seed the defaults were not chosen on (31): no contact,
    at least three arrive, and the table says so."""
    out = tmp_path / "family.json"
    proc = zswarm("family", "--members", "4", "--seed", "31", "--n", "5", "--jobs", "2",
                  "--json", str(out), timeout=900)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(out.read_text())
    assert doc["members"] == 4 and len(doc["runs"]) == 4 and set(doc["by_n"]) == {"5"}
    assert doc["contacts_total"] == 0
    assert sum(r["status"] == "arrived" for r in doc["runs"]) >= 3
    assert 0.0 < doc["filter_active_share"] < 1.0
    assert "success" in proc.stdout and "all" in proc.stdout


@pytest.mark.slow
def test_without_a_sensor_under_delay_and_loss_no_member_touches(tmp_path):
    """The certificate on what it does not see: no range sensor, 500 ms delay and 20 %
    loss (148 contacts in 8 members before the rows took the dead-reckoned pose's error
    bounds). Members may stall; none may touch."""
    out = tmp_path / "faults.json"
    proc = zswarm("family", "--members", "4", "--seed", "31", "--n", "5", "--jobs", "2",
                  "--set", "robot.sensing_radius_m=0", "--set", "network.delay_ms=500",
                  "--set", "network.loss=0.2", "--json", str(out), timeout=1200)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(out.read_text())
    assert doc["refused"] < 4
    assert doc["contacts_total"] == 0, [r for r in doc["runs"] if r["contacts"]]


def test_a_crowded_start_without_a_sensor_under_delay_and_loss_keeps_apart():
    """Family seed 51, member 14 (a 20-robot line, scattered starts 1.2 m apart), no range
    sensor, 500 ms delay and 20 % loss: every robot is inside its neighbours' possible
    sets and the rows are jointly infeasible. The relaxed QP read the rows scaled by
    |dp| and weighed every h < 0 alike, so robots behind pushed one into the robot in
    front (contact at 2.15 s). Its first 6 s: no contact, the closest centres apart by
    more than the bodies' 2 r."""
    faults = ["robot.sensing_radius_m=0", "network.delay_ms=500", "network.loss=0.2", "max_time_s=6"]
    row = family.run_member((51, 14, (5, 10, 20, 50), faults))
    assert row["n"] == 20 and row["ticks"] >= 100
    assert row["filter_infeasible_ticks"] > 500            # the crowd the test is about
    assert row["contacts"] == 0
    radius = family.member(51, 14, (5, 10, 20, 50))["robot"]["radius_m"]
    assert row["min_pair_distance_m"] > 2 * radius


def test_refused_members_are_counted_apart_with_their_reason():
    """A member whose spacing the filter cannot rest at is refused at load, as a user
    would be, and counted apart from the runs (the success rate is of those that load)."""
    seed = next(s for s in range(40) if _refused(s, 0))
    row = family.run_member((seed, 0, family.SIZES, ()))
    assert row["status"] == "refused" and "closer than the safety filter lets" in row["reason"]
    t = family.tally([row, dict(row, status="arrived", success=True)])
    assert t["refused"] == 1 and t["success_rate"] == 1.0


def _refused(seed, index):
    from zswarm.protocol import scenario as scn
    try:
        scn.validate(family.member(seed, index))
    except scn.ScenarioError:
        return True
    return False


def test_family_bad_set_is_one_line(tmp_path):
    proc = zswarm("family", "--members", "2", "--set", "safety.filter=maybe")
    assert proc.returncode == 2 and "safety.filter" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.slow
def test_scattered_12_around_an_obstacle_through_real_processes(tmp_path):
    """Default settings (slots by assignment, the safety filter): arrives, no contact, the
    thirteen processes give the in-process run's bytes (so each robot computed the same
    slots), and the replay holds the filter's series."""
    scenario = os.path.join(SCENARIOS, "scattered_12.toml")
    real, ref = str(tmp_path / "real"), str(tmp_path / "ref")
    proc = zswarm("run", scenario, "--out", real)
    assert proc.returncode == 0, proc.stderr
    import zswarm as api
    api.run(api.load_scenario(scenario), ref, in_process=True)
    s = load_summary(real)
    assert s["status"] == "arrived" and s["collisions"] == []
    assert s["min_obstacle_clearance_m"] > 0 and s["min_pair_distance_m"] > 0.4
    assert sorted(s["slots"].values()) == list(range(12))
    assert s["slots"] == load_summary(ref)["slots"]
    assert s["safety_filter"] and all(0 <= v["active_share"] < 1 for v in s["safety_filter"].values())
    from tests.test_replay import read_rrd
    rows, _, _ = read_rrd(os.path.join(real, "replay.rrd"))
    for rid in s["slots"]:                     # the filter's series, each robot every tick
        assert rows[f"/series/filter/{rid}"] == s["ticks"] and rows[f"/series/barrier/{rid}"] > 0
    for name in ("trajectory.csv", "diagnostics.csv"):
        with open(os.path.join(real, name), "rb") as a, open(os.path.join(ref, name), "rb") as b:
            assert a.read() == b.read(), name
