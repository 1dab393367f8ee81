"""zswarm: a distributed formation-control swarm over Eclipse Zenoh, one process per robot.

The Python API (``zswarm.api``)::

    import zswarm
    sc = zswarm.load_scenario("scenarios/paper_potential.toml", ["max_time_s=20"])
    run = zswarm.run(sc)                    # the real swarm; in_process=True for a quick study
    run.summary["arrived"]; run.trajectory(); run.diagnostics(); run.links()
    zswarm.open_run("runs/paper_potential").trajectory()
    zswarm.sweep(sc, grid={"network.loss": [0.0, 0.1]}, seeds=3, jobs=2)   # a data frame
    zswarm.experiments.margin(sc, vary="network.delay_ms", range=(0, 3000), seeds=3)
    sim = zswarm.Simulation(sc); sim.step(100); sim.poses(); sim.done; sim.summary()

Parts: ``zswarm.protocol`` (scenario, typed configuration, messages, keys),
``zswarm.agents`` (a robot: laws and its process), ``zswarm.world`` (physics, checks,
recording), and the command line's modules (``zswarm.cli``, ``zswarm.launching.launcher``, ...).
The API is imported on first use: a robot process importing ``zswarm.agents`` pays
nothing for it.
"""
import importlib
import os

# the folder that holds the package zswarm: a child process's PYTHONPATH finds the same zswarm
IMPORT_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# name -> the module that holds it, imported on first use
API = {**dict.fromkeys(("load_scenario", "run", "open_run", "sweep", "margin", "Run", "Margin",
                        "RunError", "ScenarioError"), "zswarm.api"),
       "Simulation": "zswarm.simulation"}
__all__ = list(API)


def __getattr__(name: str) -> object:
    if name in API:
        return getattr(importlib.import_module(API[name]), name)
    raise AttributeError(f"module 'zswarm' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(list(globals()) + list(API))
