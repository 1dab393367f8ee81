"""A user law that raises at tick 5 when its scenario sets params.explode, or returns a NaN
command from tick 5 on with params.nan: a run that fails."""
import dataclasses

from zswarm.agents.laws.potential import law as potential_law


def law(obs, setup, memory):
    if setup.params.get("explode") and obs.tick >= 5:
        raise RuntimeError("this law explodes at tick 5")
    d = potential_law(obs, setup, memory)
    if setup.params.get("nan") and obs.tick >= 5:
        d = dataclasses.replace(d, alpha_mps2=float("nan"))
    return d
