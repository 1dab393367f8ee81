"""A user law with our signature: the potential law with its gains doubled by [params]."""
from zswarm.agents.laws.potential import law as potential_law


def law(obs, setup, memory):
    d = potential_law(obs, setup, memory)
    scale = setup.params.get("scale", 1.0)
    return d.__class__(d.alpha_mps2 * scale, d.beta_radps2, d.force, d.phi_rad, d.phi_dot_radps,
                       d.e_rad, d.active, "mine", d.weight, d.lyapunov_share)
