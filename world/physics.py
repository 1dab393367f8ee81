"""Second-order unicycle of eq. (1), integrated with a fixed step. Pure numpy.

State per robot: (x_m, y_m, theta_rad, v_mps, omega_radps); inputs (alpha, beta).
Inputs are held over the step (zero-order hold). v and omega are then linear in time and
integrated exactly; x, y, theta are integrated with classical RK4, which is fourth-order
accurate for the position on curved paths where Euler drifts by O(dt) per unit time.
The actuator limits are applied first: |alpha| <= max_accel, |beta| <= max_angular_accel,
and the accelerations are cut so that |v| <= max_speed and |omega| <= max_omega at the end
of the step (so the bounded speed is reached exactly, never overshot).
"""
from __future__ import annotations

import math

import numpy as np

X, Y, TH, V, W = range(5)


def limit_inputs(state, alpha, beta, dt_s, limits):
    """Accelerations after the actuator limits, for arrays of robots."""
    a = np.clip(alpha, -limits["max_accel_mps2"], limits["max_accel_mps2"])
    b = np.clip(beta, -limits["max_angular_accel_radps2"], limits["max_angular_accel_radps2"])
    vmax, wmax = limits["max_speed_mps"], limits["max_omega_radps"]
    v_next = np.clip(state[:, V] + a * dt_s, -vmax, vmax)
    w_next = np.clip(state[:, W] + b * dt_s, -wmax, wmax)
    return (v_next - state[:, V]) / dt_s, (w_next - state[:, W]) / dt_s


def _deriv(s, a, b):
    return np.stack([s[:, V] * np.cos(s[:, TH]), s[:, V] * np.sin(s[:, TH]), s[:, W], a, b],
                    axis=1)


def step(state, alpha, beta, dt_s, limits):
    """(new_state, applied_alpha, applied_beta) one step of dt_s later."""
    state = np.asarray(state, dtype=float)
    a, b = limit_inputs(state, np.asarray(alpha, float), np.asarray(beta, float), dt_s, limits)
    k1 = _deriv(state, a, b)
    k2 = _deriv(state + 0.5 * dt_s * k1, a, b)
    k3 = _deriv(state + 0.5 * dt_s * k2, a, b)
    k4 = _deriv(state + dt_s * k3, a, b)
    new = state + dt_s / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    new[:, V] = state[:, V] + a * dt_s       # exact (and exactly at the bound)
    new[:, W] = state[:, W] + b * dt_s
    new[:, TH] = np.vectorize(_wrap, otypes=[float])(new[:, TH]) if len(new) else new[:, TH]
    return new, a, b


def _wrap(angle):
    w = math.remainder(angle, 2.0 * math.pi)
    return math.pi if w == -math.pi else w
