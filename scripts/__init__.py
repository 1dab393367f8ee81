"""zswarm: a distributed formation-control swarm over Eclipse Zenoh, one process per robot.

The Python API (``zswarm.api``)::

    import zswarm
    sc = zswarm.load_scenario("scenarios/paper_potential.toml", ["max_time_s=20"])
    run = zswarm.run(sc)                    # the real swarm; in_process=True for a quick study
    run.summary["arrived"]; run.trajectory(); run.diagnostics(); run.links()
    zswarm.open_run("runs/paper_potential").trajectory()
    zswarm.sweep("scenarios/sweep_loss_delay.toml", "runs/sweep")

Parts: ``zswarm.protocol`` (scenario, typed configuration, messages, keys),
``zswarm.agents`` (a robot: laws and its process), ``zswarm.world`` (physics, checks,
recording), and the command line's modules (``zswarm.cli``, ``zswarm.launcher``, ...).
The API is imported on first use: a robot process importing ``zswarm.agents`` pays
nothing for it.
"""
API = ("load_scenario", "run", "open_run", "sweep", "Run", "RunError", "ScenarioError")
__all__ = list(API)


def __getattr__(name):
    if name in API:
        from zswarm import api
        return getattr(api, name)
    raise AttributeError(f"module 'zswarm' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(API))
