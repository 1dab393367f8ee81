import math

import numpy as np
import pytest

from zswarm.agents.laws import Kin, advance
from zswarm.agents.lphi import lphi_control, lphi_of, lphi_rates

D = 0.5


@pytest.mark.parametrize("seed", range(6))
def test_kinematics_match_numerical_derivative(seed):
    rng = np.random.default_rng(seed)
    lead = Kin.of_row((*rng.uniform(-2, 2, 2), rng.uniform(-3, 3), rng.uniform(-1, 1), rng.uniform(-1, 1)))
    fol = Kin.of_row((*(np.array(lead.xy) + rng.uniform(1.5, 3, 2) * rng.choice([-1, 1], 2)),
                      rng.uniform(-3, 3), rng.uniform(-1, 1), rng.uniform(-1, 1)))
    l_m, phi, gamma = lphi_of(lead, fol, D)
    l_dot, phi_dot = lphi_rates(l_m, phi, gamma, lead.v_mps, lead.omega_radps, fol.v_mps,
                                fol.omega_radps, D)
    h = 1e-5
    lp, pp, _ = lphi_of(advance(lead, h), advance(fol, h), D)
    lm, pm, _ = lphi_of(advance(lead, -h), advance(fol, -h), D)
    assert l_dot == pytest.approx((lp - lm) / (2 * h), rel=1e-5, abs=1e-7)
    assert phi_dot == pytest.approx(math.remainder(pp - pm, 2 * math.pi) / (2 * h), rel=1e-5, abs=1e-7)


def simulate(theta2_0, a1=1.0, a2=0.5, t_end=6.0, dt=1e-3):
    """A kinematic follower (v2, omega2 applied directly) behind a leader moving straight."""
    v1 = 0.5
    lead = Kin.of_row((0.0, 0.0, 0.3, v1, 0.0))
    fol = Kin.of_row((-2.0, -1.5, theta2_0, 0.0, 0.0))
    l_d, phi_d = 2.0, math.pi / 3
    l0, phi0, _ = lphi_of(lead, fol, D)
    out, gammas = [], []
    steps = int(round(t_end / dt))
    for k in range(steps + 1):
        l_m, phi, gamma = lphi_of(lead, fol, D)
        out.append((k * dt, l_m, phi))
        gammas.append(gamma)
        v2, w2 = lphi_control(l_m, phi, gamma, v1, 0.0, l_d, phi_d, a1, a2, D)
        # RK2 step of the kinematic unicycle with (v2, w2) held
        fol = advance(Kin.of_row((fol.x_m, fol.y_m, fol.theta_rad, v2, w2)), dt)
        lead = advance(lead, dt)
    return out, gammas, (l0, phi0, l_d, phi_d)


@pytest.mark.parametrize("theta2_0", [0.3, 0.3 + math.pi / 3 + math.pi / 2])
def test_l_and_phi_converge_exponentially(theta2_0):
    out, gammas, (l0, phi0, l_d, phi_d) = simulate(theta2_0)
    for t, l_m, phi in out[::500]:
        assert l_m - l_d == pytest.approx((l0 - l_d) * math.exp(-1.0 * t), abs=2e-3)
        err0 = math.remainder(phi0 - phi_d, 2 * math.pi)      # the law acts on the wrapped error
        assert math.remainder(phi - phi_d, 2 * math.pi) == pytest.approx(err0 * math.exp(-0.5 * t), abs=2e-3)
    if theta2_0 > 1:      # this start passes through cos(gamma) = 0
        c = np.cos(gammas)
        assert c.min() < 0 < c.max() or abs(c).min() < 1e-2


def test_l_near_zero_keeps_the_command_finite_but_direction_dependent():
    """As l_m -> 0 phi is undefined. The A/B form has no division by l_m or cos(gamma), so the
    command stays bounded (|v2| <= |A| + |B|, A and B bounded); but its limit depends on the
    direction the reference point comes from: the law is discontinuous at l_m = 0 itself,
    where the code drops the bearing term (phi taken as phi_d)."""
    lead = Kin.of_row((0.0, 0.0, 0.0, 0.5, 0.1))
    limits = {}
    for bearing in np.linspace(-math.pi, math.pi, 13):
        for l_target in (1.0, 0.1, 1e-3, 1e-6, 1e-9):
            fol = Kin.of_row((l_target * math.cos(bearing) - D, l_target * math.sin(bearing), 0.0, 0.0, 0.0))
            l_m, phi, gamma = lphi_of(lead, fol, D)
            v2, w2 = lphi_control(l_m, phi, gamma, 0.5, 0.1, 2.0, math.pi / 3, 1.0, 0.5, D)
            assert math.isfinite(v2) and math.isfinite(w2)
            assert abs(v2) <= 2.0 + 0.5 + 2 * math.pi + 1.0 and abs(w2) <= (2.5 + 2 * math.pi + 1.0) / D
        limits[round(bearing, 3)] = v2
    assert max(limits.values()) - min(limits.values()) > 0.1      # direction-dependent limit
    at_zero = lphi_control(0.0, 0.0, 0.0, 0.5, 0.1, 2.0, math.pi / 3, 1.0, 0.5, D)
    assert at_zero[0] == pytest.approx(1.0 * 2.0 + 0.5 * math.cos(math.pi / 3))
