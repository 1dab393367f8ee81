import math

import numpy as np
import pytest

from zswarm.agents.control import HeadingMemory, law11, smoothstep, wrap
from zswarm.protocol.config import Gains, with_defaults

G = with_defaults(Gains, k1=1.0, k2=4.0, k3=4.0, force_dead_band=0.05, phi_ddot_tau_s=0.2,
                  phi_ddot_max_radps2=5.0)


def call(theta, v=0.0, omega=0.0, force=(1.0, 0.0), force_dot=(0.0, 0.0), mem=None):
    return law11(theta_rad=theta, v_mps=v, omega_radps=omega, force=force, force_dot=force_dot,
                 gains=G, dt_s=0.05, memory=mem or HeadingMemory())


@pytest.mark.parametrize("a,expected", [(0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi),
                                        (3 * math.pi, math.pi), (7.0, 7.0 - 2 * math.pi),
                                        (-4.0, -4.0 + 2 * math.pi), (2 * math.pi, 0.0)])
def test_wrap_into_minus_pi_pi(a, expected):
    w = wrap(a)
    assert -math.pi < w <= math.pi
    assert w == pytest.approx(expected, abs=1e-12)


def test_alpha_is_force_projected_on_heading_minus_damping():
    out = call(0.0, v=0.3, force=(2.0, 1.0))
    assert out.alpha_mps2 == pytest.approx(2.0 - 1.0 * 0.3)
    back = call(math.pi, v=0.0, force=(2.0, 0.0))
    assert back.alpha_mps2 == pytest.approx(-2.0)      # force behind: brake / reverse


def test_beta_turns_toward_the_force():
    left = call(0.5)            # heading left of F (phi = 0): e > 0, must turn right
    assert left.e_rad == pytest.approx(0.5) and left.beta_radps2 < 0
    right = call(-0.5)
    assert right.e_rad == pytest.approx(-0.5) and right.beta_radps2 > 0
    # the k3 term: spinning away from a fixed phi is braked
    assert call(0.0, omega=1.0).beta_radps2 == pytest.approx(-4.0)


def test_phi_dot_from_force_rate():
    # F = (1, 0), F' = (0, 2): phi' = (F x F') / |F|^2 = 2
    out = call(0.0, force_dot=(0.0, 2.0))
    assert out.phi_dot_radps == pytest.approx(2.0)
    assert out.beta_radps2 == pytest.approx(4.0 * 2.0)   # -k3 (omega - phi')


def test_dead_band_holds_heading_without_a_jump():
    weak = call(0.7, omega=0.2, force=(0.01, 0.0))
    assert not weak.active and weak.e_rad == 0.0 and weak.phi_rad == 0.7   # phi held at theta
    assert weak.beta_radps2 == pytest.approx(-4.0 * 0.2)
    # across the ramp from db to 2 db beta moves continuously
    betas = [call(0.7, omega=0.2, force=(f, 0.0)).beta_radps2 for f in np.linspace(0.049, 0.101, 400)]
    assert max(abs(np.diff(betas))) < 0.05
    assert smoothstep(0.0) == 0.0 and smoothstep(1.0) == 1.0


def test_phi_ddot_is_filtered_and_bounded():
    mem = HeadingMemory()
    call(0.0, force_dot=(0.0, 0.0), mem=mem)
    call(0.0, force_dot=(0.0, 100.0), mem=mem)    # phi' jumps: raw phi'' would be huge
    assert abs(mem.phi_ddot) <= G.phi_ddot_max_radps2 + 1e-12
