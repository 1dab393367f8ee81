"""The defence against lies (``safety.trust = "check"``, zswarm.agents.trust). Each check is
a bound an honest robot cannot break, so it raises no false alarm under delay or loss: the
bound is asserted over random drives within the actuator limits through the world's own
physics, at every age up to 3 s (a check that is looser than the bound, or tighter, fails
here), and a claim just past it is caught. Then a lying robot, a real process, caught by its
neighbours' processes."""
import math
import os
import random

import pytest

from tests.conftest import SCENARIOS, load_summary, zswarm
from tests.test_barrier import DT, LIMITS, SAFETY, _random_drive
from zswarm import centralized
from zswarm.agents import barrier, trust
from zswarm.agents.laws import Kin, dead_reckon
from zswarm.protocol import scenario as scn
from zswarm.protocol.config import LinkFaults


def _kin(row, tick=0):
    return Kin(x_m=float(row[0]), y_m=float(row[1]), theta_rad=float(row[2]), v_mps=float(row[3]),
               omega_radps=float(row[4]), tick=tick)


def _seen(row, dx=0.0):
    return Kin(x_m=float(row[0]) + dx, y_m=float(row[1]), theta_rad=float(row[2]),
               v_mps=float(row[3]), omega_radps=float(row[4]))


@pytest.mark.parametrize("seed", [4, 5, 6])
def test_an_honest_robot_inside_its_limits_breaks_neither_check(seed):
    """Its claim of ``age`` ago against where the sensor sees it now, and its claim of
    ``age`` ago followed by its claim now: no alarm, at any age from 0.05 to 3 s."""
    rnd = random.Random(seed)
    slack = trust.slack_m(None, SAFETY.point_m)
    checked = 0
    for _ in range(30):
        for age, state, start in _random_drive(rnd, filtered=False):
            claim, now = _kin(start), _kin(state[0], tick=round(age / DT))
            assert not trust.sensor_contradicts(claim, age, _seen(state[0]), safety=SAFETY,
                                                limits=LIMITS, slack=slack), (seed, age)
            assert not trust.motion_contradicts(claim, now, DT, safety=SAFETY, limits=LIMITS,
                                                slack=slack), (seed, age)
            checked += 1
    assert checked == 30 * 60


@pytest.mark.parametrize("age_s", [0.05, 0.5, 2.0])
def test_a_claim_just_past_the_bound_is_caught_and_one_just_inside_is_not(age_s):
    """Where the sensor sees the robot: its claim reckoned by ``age_s``, moved by the bound
    E(age) plus the slack, and a millimetre more (caught) or less (not)."""
    claim = Kin(x_m=0.0, y_m=0.0, theta_rad=0.0, v_mps=1.0, omega_radps=0.5, tick=0)
    slack = trust.slack_m(None, SAFETY.point_m)
    e = barrier.pose_error(age_s, 1.0, 0.5, safety=SAFETY, limits=LIMITS, admitted=False)[0]
    at = dead_reckon(claim, age_s)
    row = (at.x_m, at.y_m, at.theta_rad, at.v_mps, at.omega_radps)
    for extra, caught in ((1e-3, True), (-1e-3, False)):
        seen = _seen(row, dx=e + slack + extra)
        assert trust.sensor_contradicts(claim, age_s, seen, safety=SAFETY, limits=LIMITS,
                                        slack=slack) is caught
        later = _kin((seen.x_m, seen.y_m, seen.theta_rad, seen.v_mps, seen.omega_radps),
                     tick=round(age_s / DT))
        assert trust.motion_contradicts(claim, later, DT, safety=SAFETY, limits=LIMITS,
                                        slack=slack / 2) is caught


def test_the_slack_is_twelve_deviations_of_the_links_noise_on_the_point():
    noisy = LinkFaults(values=dict(delay_ms=0.0, jitter_ms=0.0, reorder=False, loss=0.0, ge_p=0.0,
                                   ge_r=1.0, ge_loss_good=0.0, ge_loss_bad=1.0, duplicate=0.0,
                                   noise_position_m=0.01, noise_heading_rad=0.02))
    assert trust.slack_m(noisy, 0.2) == pytest.approx(1e-6 + 12 * (0.01 + 0.2 * 0.02))
    assert trust.slack_m(None, 0.2) == 1e-6


LIE = 'attacks=[{robot=3, kind="offset", start_s=10.0, offset_m=[0.0, 3.0]}]'


def test_a_liar_is_caught_by_its_neighbours_within_2_s_and_the_honest_robots_arrive(tmp_path):
    """swarm_10 through real processes, robot 3's own process claiming 3 m to the side from
    10 s, ``safety.trust = "check"``: its neighbours catch it within 2 s of the attack's start,
    no other robot is suspected, the honest robots arrive without a contact, and the run is
    the in-process reference's byte for byte."""
    out = str(tmp_path / "caught")
    sets = ["--set", LIE, "--set", 'safety.trust="check"']
    proc = zswarm("run", os.path.join(SCENARIOS, "swarm_10.toml"), "--out", out, "--no-figures",
                  "--no-mcap", "--no-replay", *sets)
    assert proc.returncode == 0, proc.stderr[-2000:]
    s = load_summary(out)
    assert s["status"] == "arrived" and s["collisions"] == [], s["status"]
    (harm,) = s["attacks"]
    watchers = {int(r) for r, nb in _watchers(out).items() if 3 in nb}
    assert {d["observer"] for d in harm["detected_by"]} == watchers
    assert max(d["after_start_s"] for d in harm["detected_by"]) <= 2.0, harm["detected_by"]
    assert s["false_alarms"] == {} and {r["suspect"] for r in s["lie_suspicions"]} == {3}
    said = [e for e in s["events"] if e["kind"] == "pose-lie-suspected"]
    assert len(said) == len(watchers) and all(e["robots"][1] == 3 for e in said)
    ref = str(tmp_path / "ref")
    os.makedirs(ref)
    expected = centralized.write_run(scn.load(os.path.join(out, "scenario.toml")), ref)
    assert expected["attacks"] == s["attacks"] and expected["lie_suspicions"] == s["lie_suspicions"]
    with open(os.path.join(out, "trajectory.csv"), "rb") as a, \
            open(os.path.join(ref, "trajectory.csv"), "rb") as b:
        assert a.read() == b.read()


def test_in_realtime_the_liar_is_caught_and_nobody_else_is_suspected(tmp_path):
    """The realtime clock through real processes: poses come when they come (a neighbour's
    claim may be of a later tick than the state the robot decides on), and still only the
    liar is suspected."""
    out = str(tmp_path / "realtime")
    lie = 'attacks=[{robot=3, kind="offset", start_s=3.0, offset_m=[1.0, 0.0]}]'
    proc = zswarm("run", os.path.join(SCENARIOS, "swarm_10.toml"), "--out", out, "--no-figures",
                  "--no-mcap", "--no-replay", "--set", lie, "--set", 'safety.trust="check"',
                  "--set", 'clock="realtime"', "--set", "max_time_s=6")
    assert proc.returncode in (0, 3), proc.stderr[-2000:]
    s = load_summary(out)
    (harm,) = s["attacks"]
    watchers = {int(r) for r, nb in _watchers(out).items() if 3 in nb}
    assert {d["observer"] for d in harm["detected_by"]} == watchers, harm["detected_by"]
    assert max(d["after_start_s"] for d in harm["detected_by"]) <= 2.0
    assert s["false_alarms"] == {}, s["lie_suspicions"]


def _watchers(out):
    from zswarm.protocol.config import world_config
    return world_config(scn.load(os.path.join(out, "scenario.toml"))).watched


def test_with_trust_off_the_same_lie_is_measured_not_caught():
    """The harm, reported as measured: nobody suspects, and the run does not arrive."""
    sc = scn.load(os.path.join(SCENARIOS, "swarm_10.toml"), [LIE, "max_time_s=40"])
    ref = centralized.InProcess(sc)
    ref.run()
    (harm,) = ref.lies.summary()
    assert ref.reports.suspicions == [] and math.isclose(harm["claim_error_m_max"], 3.0)
    assert not ref.world.metrics()["arrived"]


@pytest.mark.parametrize("sets", [["robot.sensing_radius_m=0"], ['safety.filter="off"']])
def test_check_without_the_sensor_or_the_filter_is_refused_in_one_line(sets):
    """The defence's assumption: a robot caught lying leaves the law and is kept off by the
    filter through the range sensor alone; without either it would be invisible."""
    with pytest.raises(scn.ScenarioError) as err:
        scn.load(os.path.join(SCENARIOS, "swarm_10.toml"), ['safety.trust="check"', *sets])
    assert str(err.value).startswith("safety.trust: 'check' drops a robot caught lying")
    assert "\n" not in str(err.value)
