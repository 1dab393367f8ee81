"""A user law that raises at tick 5 when its scenario sets params.explode: a run that fails."""
from zswarm.agents.laws import potential_law


def law(obs, setup, memory):
    if setup.params.get("explode") and obs.tick >= 5:
        raise RuntimeError("this law explodes at tick 5")
    return potential_law(obs, setup, memory)
