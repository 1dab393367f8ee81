"""A user law that keeps what its Observation held (the potential law's command)."""
from zswarm.agents.laws.potential import law as potential_law


def law(obs, setup, memory):
    memory.setdefault("seen", []).append(obs)
    return potential_law(obs, setup, memory)
