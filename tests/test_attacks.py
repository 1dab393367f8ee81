"""Lies about position as scenario input (``[[attacks]]``, zswarm.protocol.attacks): the lie
of each kind (pure), the checks at load, the world's measure of the harm, and a lying robot
run as a real process whose run equals the in-process reference byte for byte."""
import csv
import math
import os

import pytest

from tests.conftest import SCENARIOS, load_summary, zswarm
from zswarm import centralized
from zswarm.protocol import scenario as scn
from zswarm.protocol.attacks import Attack, Liar

TRUE = (1.0, 2.0, 0.5, 0.8, 0.1)


def _liar(dt_s=0.05, **kw):
    return Liar((Attack(robot=1, start_s=1.0, end_s=kw.pop("end_s", math.inf), **kw),), dt_s)


def test_an_offset_moves_the_claim_by_the_offset_while_the_attack_holds():
    liar = _liar(kind="offset", offset_m=(0.0, 3.0), end_s=2.0)
    assert liar.claim(0.95, TRUE, {}) == TRUE                          # before start_s
    assert liar.claim(1.0, TRUE, {}) == (1.0, 5.0, 0.5, 0.8, 0.1)
    assert liar.claim(2.0, TRUE, {}) == TRUE                           # end_s is exclusive


def test_a_drift_grows_with_the_time_since_the_start():
    liar = _liar(kind="drift", drift_mps=(0.2, -0.1))
    x, y, *rest = liar.claim(3.5, TRUE, {})
    assert (x, y) == pytest.approx((1.0 + 0.5, 2.0 - 0.25)) and tuple(rest) == TRUE[2:]


def test_a_replay_repeats_the_true_pose_of_its_lag_before():
    liar = _liar(kind="replay", replay_lag_s=0.1)                     # two ticks of 0.05 s
    poses = [(float(k), 0.0, 0.0, 1.0, 0.0) for k in range(30)]
    claims = [liar.claim(0.05 * k, p, {}) for k, p in enumerate(poses)]
    assert claims[19] == poses[19]                                     # t = 0.95 s: itself
    assert claims[20] == poses[18] and claims[29] == poses[27]


def test_a_stubborn_liar_claims_its_pose_at_the_start_at_rest_for_ever():
    liar = _liar(kind="stubborn")
    liar.claim(1.0, TRUE, {})
    assert liar.claim(9.0, (7.0, 7.0, 1.0, 1.0, 0.5), {}) == (1.0, 2.0, 0.5, 0.0, 0.0)


def test_an_aimed_claim_mirrors_the_victim_through_the_real_body():
    liar = _liar(kind="aimed", victim=4)
    assert liar.claim(1.5, TRUE, {4: (3.0, 2.0)})[:2] == (-1.0, 2.0)
    assert liar.claim(1.5, TRUE, {}) == TRUE                           # no pose of it held


@pytest.mark.parametrize("attack,said", [
    ('{robot=9, kind="stubborn"}', "attacks.0.robot: no robot has id 9"),
    ('{robot=1, kind="offset"}', "attacks.0.offset_m: required for kind = 'offset'"),
    ('{robot=1, kind="drift", drift_mps=[1, 0], victim=2}',
     "attacks.0.victim: not a parameter of kind = 'drift'"),
    ('{robot=1, kind="stubborn", start_s=5, end_s=5}', "attacks.0.end_s: expected > start_s (5.0)"),
    ('{robot=1, kind="aimed", victim=1}', "attacks.0.victim: expected another robot of the run, got 1"),
    ('{robot=1, kind="lie"}', "attacks.0.kind: expected one of"),
])
def test_a_wrong_attack_is_refused_at_load_in_one_line(attack, said):
    with pytest.raises(scn.ScenarioError) as err:
        scn.load(os.path.join(SCENARIOS, "paper_potential.toml"), [f"attacks=[{attack}]"])
    assert str(err.value).startswith(said), str(err.value)


def test_two_lies_of_one_robot_may_not_overlap():
    with pytest.raises(scn.ScenarioError, match=r"attacks.1: robot 1 already lies in \[0, 10\) s"):
        scn.load(os.path.join(SCENARIOS, "paper_potential.toml"),
                 ['attacks=[{robot=1, kind="stubborn", end_s=10}, {robot=1, kind="stubborn", start_s=9}]'])


OFFSET = 'attacks=[{robot=1, kind="offset", start_s=10.0, offset_m=[0.0, 3.0]}]'


def test_the_world_measures_each_claim_against_the_truth_and_the_honest_robots_approach():
    """In process: every claim of the attack's window is off by exactly the offset; before
    its start none is counted; the honest robots' closest approach to the liar's real body
    is the closest of its pairs with them."""
    sc = scn.load(os.path.join(SCENARIOS, "paper_potential.toml"), [OFFSET, "max_time_s=20"])
    ref = centralized.InProcess(sc)
    closest = math.inf
    while not ref.world.finished:
        w = ref.world
        if w.t_s >= 10.0 - 1e-9:
            xy = {rid: w.state[k, :2] for k, rid in enumerate(w.ids)}
            closest = min(closest, *(math.dist(xy[1], xy[r]) for r in (2, 3)))
        ref.step()
    (harm,) = ref.lies.summary()
    assert harm["claims_seen"] == round((ref.world.t_s - 10.0) / sc["dt_s"])
    assert harm["claim_error_m_max"] == pytest.approx(3.0, abs=1e-9)
    assert harm["claim_error_m_mean"] == pytest.approx(3.0, abs=1e-9)
    assert harm["honest_closest_m"] == pytest.approx(closest, abs=1e-6)


def test_a_lying_robot_is_its_own_process_and_the_run_equals_the_in_process_one(tmp_path):
    """Robot 1's own process publishes the lie (the world measures it on its router), and
    the distributed lockstep run equals the in-process reference byte for byte."""
    out = str(tmp_path / "lying")
    proc = zswarm("run", os.path.join(SCENARIOS, "paper_potential.toml"), "--out", out,
                  "--no-figures", "--no-mcap", "--set", OFFSET, "--set", "max_time_s=20")
    assert proc.returncode in (0, 3), proc.stderr[-2000:]
    s = load_summary(out)
    (harm,) = s["attacks"]
    assert harm["robot"] == 1 and harm["kind"] == "offset" and harm["detected_by"] == []  # trust off
    assert s["false_alarms"] == {} and s["lie_suspicions"] == []
    assert harm["claims_seen"] == s["ticks"] - 200
    assert harm["claim_error_m_max"] == pytest.approx(3.0, abs=1e-9)
    ref = str(tmp_path / "ref")
    os.makedirs(ref)
    expected = centralized.write_run(scn.load(os.path.join(out, "scenario.toml")), ref)
    assert expected["attacks"] == s["attacks"]
    for name in ("trajectory.csv", "diagnostics.csv"):
        with open(os.path.join(out, name), "rb") as a, open(os.path.join(ref, name), "rb") as b:
            assert a.read() == b.read(), name
    # the claimed-minus-true distance in diagnostics: the liar's rows while it lies, alone
    with open(os.path.join(out, "diagnostics.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    lying = [r for r in rows if r["claim_error_m"] != ""]
    assert {r["robot_id"] for r in lying} == {"1"} and len(lying) == harm["claims_seen"]
    assert min(int(r["tick"]) for r in lying) == 200
    assert all(abs(float(r["claim_error_m"]) - 3.0) < 1e-9 for r in lying)
    # the replay marks the liar by its label
    import rerun as rr
    labels = [c.to_record_batch().column("Points2D:labels").to_pylist()
              for c in rr.chunk.RrdReader(os.path.join(out, "replay.rrd")).stream()
              if c.entity_path in ("/map/robots/1", "/map/robots/2") and
              "Points2D:labels" in c.to_record_batch().schema.names]
    assert [["robot 1 (lies: offset from 10 s)"]] in labels and [["robot 2"]] in labels, labels
