"""The per-tick maths compiled by mypyc (setup.py): the robot's hot modules, the safety
envelope, the radio's event loop and the world's physics step and checks, in use after the
install, the same floats as their Python source to the bit, and never used once a source
of their group (or of a group it calls) has changed (zswarm.protocol.compiled)."""
import importlib.util
import math
import os
import random
import subprocess
import sys

import pytest
from conftest import SCENARIOS, package_copy
from test_force_rate import CASES, jittered

from zswarm.agents import _compiled
from zswarm.agents.laws import Setup
from zswarm.protocol import compiled as group
from zswarm.protocol import scenario as scn
from zswarm.protocol.config import robot_config
from zswarm.protocol.kinematics import Kin

ROOT = os.path.dirname(SCENARIOS)
PURE = bool(os.environ.get("ZSWARM_PURE"))
pytestmark = pytest.mark.skipif(PURE, reason="installed with ZSWARM_PURE=1: nothing compiled")


def source_of(name: str, folder: str = "agents"):
    """zswarm.<folder>.<name> loaded from its .py under another name (the Python it came from)."""
    spec = importlib.util.spec_from_file_location(f"pure_{name}", os.path.join(ROOT, folder, f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod           # its dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_the_install_compiled_the_hot_modules():
    assert [name for name in _compiled.HOT if not _compiled.compiled(name)] == []
    assert group.compiled("zswarm.protocol.links", "dcf")
    assert group.compiled("zswarm.protocol", "envelope")
    assert group.compiled("zswarm.world", "physics") and group.compiled("zswarm.world", "checks")


def random_world(rng, n: int):
    """A state of n robots (some touching, some far), applied inputs beyond the limits."""
    import numpy as np
    spread = float(rng.choice([0.3, 2.0, 8.0]))
    state = np.column_stack([rng.normal(0, spread, (n, 2)), rng.uniform(-4, 4, n),
                             rng.normal(0, 1.5, n), rng.normal(0, 3, n)])
    return state, rng.normal(0, 4, n), rng.normal(0, 8, n)


def test_the_compiled_physics_step_gives_the_sources_floats():
    """The world's step on Python floats (every robot count it serves), compiled and from
    its source: the same state and applied inputs to the bit, headings past pi wrapped."""
    import numpy as np

    from zswarm.world import physics
    pure = source_of("physics", "world")
    sc = scn.load(f"{SCENARIOS}/swarm_10.toml")
    from zswarm.protocol.config import limits_of
    limits = limits_of(sc)
    rng = np.random.default_rng(5)
    wrapped = 0
    for _ in range(600):
        state, alpha, beta = random_world(rng, int(rng.integers(1, physics.SCALAR_UP_TO + 1)))
        state[:, 2] = rng.choice([-1.0, 1.0], len(state)) * rng.uniform(3.0, math.pi, len(state))
        got = physics.step_scalar(state, alpha, beta, 0.05, limits)
        want = pure.step_scalar(state, alpha, beta, 0.05, limits)
        assert all(g.tobytes() == w.tobytes() for g, w in zip(got, want, strict=True))
        wrapped += int(np.sum(np.abs(state[:, 2] + 0.05 * state[:, 4]) >= math.pi))
    assert wrapped > 100                        # the wrap's branch taken


def test_the_compiled_checks_give_the_sources_episodes_and_metrics():
    """The monitor on Python floats, compiled and from its source, over ticks of the same
    robots: the same collisions begun, minima, clearances and formation errors to the bit."""
    import numpy as np
    from test_checks import monitors

    from zswarm.world import checks, physics
    pure = source_of("checks", "world")
    rng = np.random.default_rng(9)
    began = 0
    for _ in range(200):
        n = int(rng.integers(1, physics.SCALAR_UP_TO + 1))
        mons = monitors(rng, n, (checks.Monitor, pure.Monitor))
        ids = mons[0].ids
        for tick in range(5):
            state, _, _ = random_world(rng, n)
            live = None if rng.random() < 0.5 else set(ids[:int(rng.integers(0, n + 1))])
            got, want = (m.observe_floats(tick, 0.05 * tick, state, live) for m in mons)
            assert got == want
            began += len(got)
            for name in ("min_pair_m", "min_clearance_m", "min_clearance_by_robot", "contacts",
                         "collisions", "last_formation_error_m", "sq_err_sum", "sq_err_count"):
                assert getattr(mons[0], name) == getattr(mons[1], name), name
    assert began > 50                           # contacts among them


def test_the_compiled_radio_decides_as_its_source():
    """The radio's event loop compiled and from source: on 30 robots at 1 Mbit/s (queues,
    collisions, fading, shadowing) every frame's causes and delays equal to the bit."""
    import numpy as np

    from zswarm.protocol.links import dcf, radio
    pure = source_of("dcf", os.path.join("protocol", "links"))
    params = radio.RadioParams.of(dict(scn._table({}, radio.KEYS, "network.radio."), rate_mbps=1.0,
                                       fading="nakagami", shadowing_db=4.0))
    xy = np.random.default_rng(3).uniform(0, 40, (30, 2))
    chans = [m.RadioChannel(params, 30, seed=9, dt_s=0.05) for m in (dcf, pure)]
    got: list[list] = [[], []]
    for tick in range(60):
        live = np.arange(30) != tick % 7
        for out, ch in zip(got, chans, strict=True):
            out += [(d.src, d.seq, d.cause.tolist(), d.delay_s.tobytes())
                    for d in ch.offer(tick, xy + 0.1 * tick, [110 + tick % 9] * 30, live) + ch.advance()]
    assert len(got[0]) > 1000 and got[0] == got[1]
    assert any(2 in c for _, _, c, _ in got[0])          # collisions among them


@pytest.mark.parametrize("name,sets,rid", CASES)
def test_the_compiled_force_pass_gives_the_sources_floats(name, sets, rid):
    from zswarm.agents import force_rate
    pure = source_of("force_rate")
    sc = scn.load(f"{SCENARIOS}/{name}", sets)
    setup = Setup.of(robot_config(sc, rid))
    rnd = random.Random(rid + 100)
    for _ in range(40):
        obs = jittered(setup, sc, rnd, spread_m=0.8)
        near = {999: Kin.of_row((obs.own.x_m + rnd.uniform(-1, 1), obs.own.y_m + rnd.uniform(-1, 1),
                                 0.0, 0.0, 0.0))}
        own, vown = obs.own.xy, obs.own.velocity
        others = {j: k.xy for j, k in obs.neighbours.items()}
        vel = {j: k.velocity for j, k in obs.neighbours.items()}
        got, want = {}, {}
        a = force_rate.force_and_rate(setup, own, vown, others, vel, near=near, found=got)
        b = pure.force_and_rate(setup, own, vown, others, vel, near=near, found=want)
        assert a == b and got == want


def test_the_compiled_envelope_gives_the_sources_floats():
    """Every function of the safety envelope, compiled and from its source, on random limits:
    the same floats to the bit (the filter's comparison below imports the compiled one)."""
    import inspect

    from zswarm.protocol import envelope
    pure = source_of("envelope", "protocol")
    names = [n for n, f in inspect.getmembers(pure, inspect.isfunction) if f.__module__ == pure.__name__]
    assert len(names) >= 10 and group.compiled("zswarm.protocol", "envelope")
    rnd = random.Random(11)
    for _ in range(300):
        for name in names:
            params = inspect.signature(getattr(pure, name)).parameters
            args = {p: rnd.uniform(0.0, 3.0) for p in params}
            if "point_m" in args:
                args["point_m"] = rnd.uniform(0.05, 0.5)
            assert getattr(envelope, name)(**args) == getattr(pure, name)(**args), name


def test_the_compiled_filter_gives_the_sources_commands():
    from zswarm.agents import barrier
    from zswarm.agents.laws import Decision
    pure = source_of("barrier")
    sc = scn.load(f"{SCENARIOS}/swarm_10.toml", ["obstacles=[{center_m=[1.0,1.0],radius_m=0.8}]"])
    cfg = robot_config(sc, 1)
    rnd = random.Random(7)
    codes = set()
    for _ in range(400):
        own = Kin.of_row((rnd.uniform(-3, 3), rnd.uniform(-3, 3), rnd.uniform(-math.pi, math.pi),
                          rnd.uniform(-0.5, 1.0), rnd.uniform(-1, 1)))
        rows = [dict(x_m=rnd.uniform(-3, 3), y_m=rnd.uniform(-3, 3), theta_rad=rnd.uniform(-3, 3),
                     v_mps=rnd.uniform(-0.5, 1.0), omega_radps=rnd.uniform(-1, 1),
                     age_s=rnd.choice([0.0, 0.05, 0.3])) for _ in range(rnd.randint(0, 8))]
        alpha, beta = rnd.uniform(-3, 3), rnd.uniform(-3, 3)
        kw = dict(safety=cfg.safety, limits=cfg.limits, dt_s=cfg.dt_s)
        others = [Kin(**r) for r in rows]
        law = Decision(alpha_mps2=alpha, beta_radps2=beta)
        a = barrier.safe_command(own, law, others, cfg.obstacles, **kw)
        b = pure.safe_command(own, law, others, cfg.obstacles, **kw)
        assert (a.alpha_mps2, a.beta_radps2, a.filter_code, a.barrier_min_mps) == \
            (b.alpha_mps2, b.beta_radps2, b.filter_code, b.barrier_min_mps)
        codes.add(a.filter_code)
    assert codes == {barrier.UNCHANGED, barrier.CHANGED, barrier.RELAXED}   # every branch


def package_tree(tmp_path, edit: str | None):
    """zswarm laid out as installed with copies of agents/ and protocol/ (their compiled
    modules too: conftest.package_copy); ``edit``: the source (a path under the package)
    changed after the compile. Which modules are compiled when core is imported: core's
    file, the safety envelope's flag, then each of HOT's."""
    files = {}
    if edit:
        with open(os.path.join(ROOT, edit), encoding="utf-8") as fh:
            files[edit] = fh.read() + "\n# edited after the install\n"
    env = package_copy(tmp_path, ("agents", "protocol"), files)
    code = ("import zswarm.agents.core as c\n"
            "from zswarm.agents._compiled import HOT, compiled\n"
            "from zswarm.protocol.compiled import compiled as group_compiled\n"
            "print(c.__file__.rsplit('/', 1)[-1], group_compiled('zswarm.protocol', 'envelope'),"
            " *(compiled(n) for n in HOT))")
    return subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                          env=env, timeout=120)


def test_an_edited_source_outranks_its_compiled_module(tmp_path):
    proc = package_tree(tmp_path, edit="agents/barrier.py")
    assert proc.returncode == 0, proc.stderr[-2000:]
    # all of the robot's group, not some; the envelope it calls is its own group's, unedited
    assert proc.stdout.split() == ["core.py", "True"] + ["False"] * len(_compiled.HOT)
    assert "compiled modules changed since they were compiled: using their sources" in proc.stderr


def test_an_edited_envelope_sends_its_compiled_callers_to_their_sources_too(tmp_path):
    """The filter's compiled modules call the envelope's compiled functions directly: an
    edited envelope.py loads from its source, and so does every module of the robot's
    group (protocol.compiled.USES), so no compiled caller keeps the stale envelope."""
    proc = package_tree(tmp_path, edit="protocol/envelope.py")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == ["core.py", "False"] + ["False"] * len(_compiled.HOT)
    assert proc.stderr.count("changed since they were compiled: using their sources") == 2


def test_an_unedited_copy_keeps_its_compiled_modules(tmp_path):
    proc = package_tree(tmp_path, edit=None)
    assert proc.returncode == 0, proc.stderr[-2000:]
    name, *flags = proc.stdout.split()
    assert name.startswith("core.cpython-") and flags == ["True"] * (1 + len(_compiled.HOT))
    assert "changed since" not in proc.stderr


def test_an_edited_world_check_sends_the_worlds_group_to_its_sources(tmp_path):
    """The world's group is all or nothing too: with checks.py edited after the install,
    physics loads from its source beside it (and the robot's groups stay compiled)."""
    files = {}
    with open(os.path.join(ROOT, "world", "checks.py"), encoding="utf-8") as fh:
        files["world/checks.py"] = fh.read() + "\n# edited after the install\n"
    env = package_copy(tmp_path, ("world",), files)
    code = ("import zswarm.world.core\n"
            "from zswarm.protocol.compiled import compiled\n"
            "print(*(compiled('zswarm.world', n) for n in ('physics', 'checks')),"
            " compiled('zswarm.agents', 'core'))")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == ["False", "False", "True"]
    assert "zswarm.world: compiled modules changed since they were compiled" in proc.stderr
    unedited = package_copy(tmp_path / "again", ("world",), {})
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                          env=unedited, timeout=120)
    assert proc.stdout.split() == ["True", "True", "True"], proc.stderr[-2000:]
