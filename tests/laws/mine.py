"""A user law with our signature: the potential law with its gains doubled by [params]."""
from dataclasses import replace

from zswarm.agents.laws.potential import law as potential_law


def law(obs, setup, memory):
    d = potential_law(obs, setup, memory)
    scale = setup.params.get("scale", 1.0)
    return replace(d, alpha_mps2=d.alpha_mps2 * scale, mode="mine")
