import math
import os
import re
import subprocess
import sys

import pytest

from tests.conftest import ROOT, SCENARIOS
from zswarm.protocol import formation
from zswarm.protocol import scenario as scn

PAPER = os.path.join(SCENARIOS, "paper_potential.toml")


def test_paper_scenario_loads_with_defaults():
    sc = scn.load(PAPER)
    assert sc["target"]["position_m"] == [25.0, 20.0]
    assert sc["runtime"]["liveness_timeout_s"] > 0
    d = [e[2] for e in formation.edges(sc)]
    assert d == pytest.approx([3.0, 3.0, 3.0])


@pytest.mark.parametrize("override,message", [
    ("targte.position_m=[1,2]", "unknown key 'targte'"),
    ("gains.k9=1", "unknown key 'gains.k9'"),
    ("dt_s=-1", "dt_s: expected a value > 0"),
    ("dt_s=\"fast\"", "dt_s: expected a finite number"),
    ("target.position_m=[1]", "target.position_m: expected [x, y]"),
    ("clock=\"warp\"", "clock: expected one of"),
    ("robots.1.id=1", "robots.1.id: robot id 1 appears twice"),
    ("robots.0.start_m=[7.0,9.5]", "robots.0.start_m: robot 1 starts inside obstacles.0"),
    ("robots.2.start_m=[0.1,3.0]", "robots.2.start_m: robot 3 starts overlapping robot 2"),
    ("network.loss=2", "network.loss: expected a value in [0, 1]"),
    ("formation.shape=\"star\"", "formation.shape: expected one of"),
    ("robots.5.id=2", "index 5 out of range"),
])
def test_bad_scenarios_give_one_line_errors(override, message):
    with pytest.raises(scn.ScenarioError) as err:
        scn.load(PAPER, [override])
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_overrides_and_round_trip(tmp_path):
    sc = scn.load(PAPER, ["target.position_m=[20,10]", "obstacles.0.radius_m=1.5", "name=x"], seed=7)
    assert sc["target"]["position_m"] == [20.0, 10.0]
    assert sc["obstacles"][0]["radius_m"] == 1.5 and sc["seed"] == 7 and sc["name"] == "x"
    path = tmp_path / "s.toml"
    path.write_text(scn.dumps(sc))
    assert scn.load(str(path)) == sc


def test_missing_file_and_missing_key(tmp_path):
    with pytest.raises(scn.ScenarioError, match="not found"):
        scn.load(str(tmp_path / "nope.toml"))
    p = tmp_path / "s.toml"
    p.write_text('name = "x"\n')
    with pytest.raises(scn.ScenarioError, match="missing required key 'dt_s'"):
        scn.load(str(p))


def test_check_refuses_a_law_that_run_would_refuse():
    from tests.conftest import zswarm
    bad = zswarm("check", PAPER, "--set", 'formation.law="bogus"')
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr.strip().splitlines() == [bad.stderr.strip()]
    assert "formation.law: unknown law 'bogus'" in bad.stderr and "Traceback" not in bad.stderr
    ours = zswarm("check", PAPER)
    assert ours.returncode == 0 and 'law = "potential"' in ours.stdout


def test_version():
    from tests.conftest import zswarm
    proc = zswarm("--version")
    assert proc.returncode == 0 and proc.stdout.startswith("zswarm 0.")


def test_scenario_key_reference_is_made_from_the_schema():
    """docs/scenario-keys.md is what `zswarm keys` prints, and it names every key of the
    shipped paper scenario (dotted, arrays indexed as N)."""
    from zswarm.protocol.scenario_keys import reference
    here = os.path.dirname(SCENARIOS)
    with open(os.path.join(here, "docs", "scenario-keys.md"), encoding="utf-8") as fh:
        assert fh.read() == reference(), "regenerate it: zswarm keys > docs/scenario-keys.md"

    def keys(value, prefix=""):
        if isinstance(value, dict):
            for k, v in value.items():
                yield from keys(v, f"{prefix}{k}.")
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for v in value:
                yield from keys(v, f"{prefix}N.")
        else:
            yield prefix[:-1]
    listed = {line.split("`")[1] for line in reference().splitlines() if line.startswith("| `")}
    raw = scn.read_toml(PAPER)
    missing = {k for k in keys(raw) if k not in listed and not k.startswith("params.")}
    assert not missing, missing


def test_every_key_has_a_meaning_and_the_json_schema_is_committed():
    from zswarm.protocol import scenario_keys
    from zswarm.protocol.scenario_meanings import MEANINGS
    assert set(scenario_keys.keys()) == set(MEANINGS)
    assert all(MEANINGS[k].strip() for k in MEANINGS)
    here = os.path.dirname(SCENARIOS)
    with open(os.path.join(here, "docs", "scenario.schema.json"), encoding="utf-8") as fh:
        assert fh.read() == scenario_keys.json_schema(), \
            "regenerate it: zswarm keys --json-schema > docs/scenario.schema.json"


def test_the_json_schema_takes_our_scenarios_and_refuses_what_run_refuses():
    import glob
    import json

    import jsonschema

    from zswarm.protocol import scenario_keys
    schema = json.loads(scenario_keys.json_schema())
    jsonschema.Draft202012Validator.check_schema(schema)
    check = jsonschema.Draft202012Validator(schema)
    files = [f for f in glob.glob(os.path.join(SCENARIOS, "*.toml")) if "sweep" not in f]
    assert len(files) >= 6
    for path in files:
        errors = list(check.iter_errors(scn.read_toml(path)))
        assert not errors, (path, errors[0].message)
    bad = scn.read_toml(PAPER)
    bad["gains"]["k9"] = 1.0
    bad["robot"]["radius_m"] = -0.1
    bad["clock"] = "sometimes"
    messages = " ".join(e.message for e in check.iter_errors(bad))
    assert "'k9' was unexpected" in messages and "-0.1" in messages and "'sometimes'" in messages


SWARM = os.path.join(SCENARIOS, "swarm_10.toml")


@pytest.mark.parametrize("overrides,message", [
    (["safety.brake_share=0"], "safety.brake_share: expected a value in (0, 1], got 0.0"),
    (["robot.sensing_radius_m=2.0"],
     "robot.sensing_radius_m: 2 m is shorter than the safety filter's first-sight range 5.80 m"),
    (["target.position_m=[30.0, 0.0]", "obstacles=[{center_m=[30.5, 0.0], radius_m=1.0}]"],
     "target.position_m: inside obstacles.0"),
    (["formation.side_m=1.0"], "formation.side_m: the slots of robots"),
])
def test_what_breaks_the_certificate_is_refused_in_one_line(overrides, message):
    with pytest.raises(scn.ScenarioError) as err:
        scn.load(SWARM, overrides)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_refusals_name_the_smallest_value_that_works():
    """The spacing refusal names the side that works, and that side loads; the sensor's
    default is the first-sight range, which loads, and 1 cm less does not."""
    with pytest.raises(scn.ScenarioError) as err:
        scn.load(SWARM, ["formation.side_m=1.0"])
    text = str(err.value)
    assert "closer than the safety filter lets two robots rest (1.30 m" in text
    works = float(text.split("formation.side_m >= ")[1].split(" ")[0])
    scn.load(SWARM, [f"formation.side_m={works}"])
    sc = scn.load(SWARM)
    assert sc["robot"]["sensing_radius_m"] == 5.8
    with pytest.raises(scn.ScenarioError):
        scn.load(SWARM, ["robot.sensing_radius_m=5.75"])
    assert scn.load(SWARM, ["robot.sensing_radius_m=0"])["robot"]["sensing_radius_m"] == 0
    # without the filter nothing of this applies: the paper's files keep their 2 m sensor
    assert scn.load(PAPER)["robot"]["sensing_radius_m"] == 2.0
    scn.load(SWARM, ["safety.filter=\"off\"", "formation.side_m=1.0", "robot.sensing_radius_m=2.0"])


def test_without_a_range_sensor_the_filter_hears_every_robot():
    from zswarm.protocol.config import robot_config
    sc = scn.load(SWARM, ["robot.sensing_radius_m=0"])
    cfg = robot_config(sc, 1)
    assert set(cfg.watch) == set(scn.robot_ids(sc)) - {1}
    assert set(cfg.law_watch) == set(formation.neighbours(sc, 1)) < set(cfg.watch)
    on = robot_config(scn.load(SWARM), 1)
    assert set(on.watch) == set(on.law_watch)


def test_a_formation_that_cannot_rest_at_the_target_is_refused_and_one_that_can_loads():
    """A 10-robot ring (side 2 m: radius 3.24 m) about the target with a disc of 1 m on
    the ring: in every rotation a slot lies within 1 + 0.2 + 2 x 0.2 + 0.1 = 1.7 m of the
    disc's centre (slots 2 m apart leave at most 1.0 m to each side), so it cannot rest:
    refused in one line naming the obstacle. The same disc inside the ring (1.3 m off the target) or 3 m
    outside it loads, and so does a line through it (a rotation clears it)."""
    ring = ["formation.shape=\"polygon\"", "formation.side_m=2.0", "target.position_m=[30, 15]"]
    radius = 2.0 / (2 * math.sin(math.pi / 10))

    def with_disc(dx, shape=()):
        return ring + list(shape) + [f"obstacles=[{{center_m=[{30 + dx}, 15], radius_m=1.0}}]"]
    with pytest.raises(scn.ScenarioError) as err:
        scn.load(SWARM, with_disc(radius))
    text = str(err.value)
    assert text.startswith("obstacles.0: the formation cannot rest at target.position_m") and "1.70 m" in text
    assert "\n" not in text
    scn.load(SWARM, with_disc(1.3))
    scn.load(SWARM, with_disc(radius + 3.0))
    scn.load(SWARM, with_disc(4.0, ["formation.shape=\"line\""]))
    # without the filter the bodies alone: 1 + 0.2 = 1.2 m, still more than a 1.0 m half-gap
    with pytest.raises(scn.ScenarioError, match="its radius \\+ robot.radius_m\\)"):
        scn.load(SWARM, with_disc(radius) + ["safety.filter=\"off\"", "robot.sensing_radius_m=2"])


def test_a_scenario_loaded_before_the_fork_is_given_back_once_and_only_while_its_file_is_the_same(
        tmp_path, monkeypatch):
    """The fork server loads a run's scenario once for all its robots
    (scn.load_before_fork): ``load`` of that file with no overrides gives it back once, equal
    to a fresh load; a second load, a load with overrides, or a file whose bytes changed
    since reads the file; a file that does not load is not kept, and its load still refuses
    it in one line."""
    monkeypatch.setattr(scn, "_LOADED_BEFORE_FORK", {})
    path = tmp_path / "scenario.toml"
    path.write_text(scn.dumps(scn.load(os.path.join(SCENARIOS, "swarm_10.toml"))))
    scn.load_before_fork(str(path))
    kept = scn._LOADED_BEFORE_FORK[os.path.realpath(path)][1]
    first = scn.load(str(tmp_path / "." / "scenario.toml"))      # the same file by another name
    assert first is kept and first == scn.load(str(path))         # once, then read again
    assert not scn._LOADED_BEFORE_FORK
    scn.load_before_fork(str(path))
    assert scn.load(str(path), ["max_time_s=3"])["max_time_s"] == 3    # overrides: read
    scn.load_before_fork(str(path))
    assert kept["max_time_s"] != 7.5
    path.write_text(re.sub(r"^max_time_s = .*$", "max_time_s = 7.5", path.read_text(), count=1,
                           flags=re.M))
    assert scn.load(str(path))["max_time_s"] == 7.5                  # the file as it is now
    scn.load_before_fork(str(path))
    path.unlink()                                                    # gone since: one line
    with pytest.raises(scn.ScenarioError, match="scenario file not found"):
        scn.load(str(path))
    bad = tmp_path / "bad.toml"
    bad.write_text("max_time_s = [")
    scn.load_before_fork(str(bad))
    assert os.path.realpath(bad) not in scn._LOADED_BEFORE_FORK
    with pytest.raises(scn.ScenarioError, match="not valid TOML"):
        scn.load(str(bad))


WARMED_START = """
import os, sys
from zswarm.launching import forkserver
from zswarm.protocol import scenario as scn
forkserver.prepare([sys.argv[1]])
kept = scn._LOADED_BEFORE_FORK[os.path.realpath(sys.argv[1])][1]
assert kept == scn.validate(scn.read_toml(sys.argv[1])), "the warm-up changed the scenario"
before = set(sys.modules)
# a robot's start-up after the fork (zswarm.agents.process.main, short of its session)
from zswarm.agents.process import AgentShell
from zswarm.protocol import security  # noqa: F401
from zswarm.protocol.config import robot_config
from zswarm.protocol.keys import Keys
sc = scn.load(sys.argv[1])
assert sc is kept
AgentShell(robot_config(sc, scn.robot_ids(sc)[-1]), Keys("warm"))
print(sorted(set(sys.modules) - before))
"""


@pytest.mark.parametrize("name", ["swarm_10.toml", "paper_leader_follower.toml"])
def test_the_fork_server_warms_what_every_robot_imports_and_leaves_the_scenario_as_loaded(name):
    """The fork server builds one robot's config and core before it forks (``prepare``):
    the scenario stays as loaded, and a robot's start-up after it (its load, its config,
    its shell: another robot than the warmed one) imports no module of its own (each one
    compiled from source in every robot where no bytecode is written)."""
    out = subprocess.run([sys.executable, "-c", WARMED_START, os.path.join(SCENARIOS, name)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_the_fork_server_never_imports_a_users_law(tmp_path):
    """A user's law module may do anything as it is imported (this one never returns): the
    fork server's warm-up leaves it to each robot."""
    path = tmp_path / "mine.toml"
    path.write_text(scn.dumps(scn.load(os.path.join(SCENARIOS, "paper_potential.toml"),
                                       ['formation.law="tests.laws.never_ready:law"'])))
    out = subprocess.run([sys.executable, "-c", "import sys; from zswarm.launching import forkserver; "
                          "from zswarm.protocol import scenario as scn; forkserver.prepare([sys.argv[1]]); "
                          "print(len(scn._LOADED_BEFORE_FORK), 'tests.laws.never_ready' in sys.modules)",
                          str(path)], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "1 False"        # loaded for the robots, its law not imported
