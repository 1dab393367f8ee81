"""Our control laws are found by name, one file each in zswarm.agents.laws: what each
declares (leader-follower or not, its meaning) is read without importing it, a wrong name
is one line naming ours, and a new law is one file in that package (added here to a copy
of the package, as a user would), flown by real robot processes."""
import os
import subprocess
import sys

import pytest

from tests.conftest import SCENARIOS, load_summary, package_copy
from zswarm import centralized
from zswarm.agents import registry
from zswarm.agents.laws import LawError, combined, lphi, potential
from zswarm.protocol import formation, laws
from zswarm.protocol import scenario as scn

CLI = [sys.executable, "-m", "zswarm.cli"]

CREEP = '''"""creep: the potential law at half its acceleration (a law added as one file)."""
from dataclasses import replace

from zswarm.agents.laws import potential

LEADER_FOLLOWER = False
MEANING = "creep (the potential law at half its acceleration)"


def law(obs, setup, memory):
    d = potential.law(obs, setup, memory)
    return replace(d, alpha_mps2=0.5 * d.alpha_mps2, mode="creep")
'''


def test_each_law_declares_what_the_world_reads_of_it_and_is_found_by_name():
    found = laws.declared()
    assert list(found) == ["combined", "lphi", "potential"]
    assert {n for n, d in found.items() if d.leader_follower} == {"lphi", "combined"}
    for name, module in (("potential", potential), ("lphi", lphi), ("combined", combined)):
        assert registry.resolve(name) is module.law
        assert found[name].leader_follower is module.LEADER_FOLLOWER
        assert found[name].meaning == module.MEANING
    assert formation.leader_follower_law({"law": "combined"})
    assert not formation.leader_follower_law({"law": "tests.laws.mine:law"})
    with pytest.raises(LawError) as err:
        registry.resolve("bogus")
    assert str(err.value).startswith("formation.law: unknown law 'bogus' (ours: combined, lphi, potential;")


def test_a_new_law_is_one_file_in_the_laws_package(tmp_path):
    """zswarm laid out as installed, its robot part copied: one file added to agents/laws;
    `zswarm keys` says its meaning, and a run of real processes flies it (mode "creep" in
    diagnostics.csv), arriving later than the potential law it slows."""
    env = package_copy(tmp_path, ("agents",), {"agents/laws/creep.py": CREEP})
    keys = subprocess.run([*CLI, "keys"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert keys.returncode == 0 and "creep (the potential law at half its acceleration)" in keys.stdout
    out = str(tmp_path / "run")
    done = subprocess.run([*CLI, "run", os.path.join(SCENARIOS, "paper_potential.toml"), "--out", out,
                           "--set", 'formation.law="creep"', "--no-figures", "--no-mcap", "--no-replay",
                           "--quiet"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    s = load_summary(out)
    assert s["status"] == "arrived" and s["law"] == "creep"
    ref = tmp_path / "potential"
    ref.mkdir()
    plain = centralized.write_run(scn.load(os.path.join(SCENARIOS, "paper_potential.toml")), str(ref))
    assert s["arrival_time_s"] > 1.05 * plain["arrival_time_s"], (s, plain["arrival_time_s"])
    with open(os.path.join(out, "diagnostics.csv")) as fh:
        modes = {line.split(",")[8] for line in list(fh)[1:]}
    assert modes == {"creep"}
