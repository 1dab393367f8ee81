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
from typing import TYPE_CHECKING, TypeAlias

import numpy as np
import numpy.typing as npt

from zswarm.protocol.geometry import wrap_rad
from zswarm.protocol.kinematics import STATE_FIELDS

if TYPE_CHECKING:
    from zswarm.protocol.config import Limits

# an explicit alias: mypyc's compile at install type-checks this module where numpy may
# not be installed yet, and there an unannotated alias of an unknown module is no type
Arr: TypeAlias = npt.NDArray[np.float64]

X, Y, TH, V, W = (STATE_FIELDS.index(f) for f in ("x_m", "y_m", "theta_rad", "v_mps", "omega_radps"))


def _clip(x: Arr, lo: float, hi: float) -> Arr:
    return np.minimum(np.maximum(x, lo), hi)     # np.clip is several times slower on small arrays


def limit_inputs(state: Arr, alpha: Arr, beta: Arr, dt_s: float, limits: Limits) -> tuple[Arr, Arr]:
    """Accelerations after the actuator limits, for arrays of robots."""
    amax, bmax = limits.max_accel_mps2, limits.max_angular_accel_radps2
    a = _clip(alpha, -amax, amax)
    b = _clip(beta, -bmax, bmax)
    vmax, wmax = limits.max_speed_mps, limits.max_omega_radps
    v_next = _clip(state[:, V] + a * dt_s, -vmax, vmax)
    w_next = _clip(state[:, W] + b * dt_s, -wmax, wmax)
    return (v_next - state[:, V]) / dt_s, (w_next - state[:, W]) / dt_s


# up to this many robots the step (and the world's checks and range sensor) run on Python
# floats: numpy's cost per call is most of it for a few robots. The same operations in the
# same order: bit for bit the numpy step's result (tests/test_physics.py). At 10 robots the
# step on arrays took 37 us, on floats 40 from source and 6 compiled (zswarm.protocol.compiled)
SCALAR_UP_TO = 12


def step(state: npt.ArrayLike, alpha: npt.ArrayLike, beta: npt.ArrayLike, dt_s: float,
         limits: Limits) -> tuple[Arr, Arr, Arr]:
    """(new_state, applied_alpha, applied_beta) one step of dt_s later."""
    state = np.asarray(state, dtype=float)
    if len(state) <= SCALAR_UP_TO:
        return step_scalar(state, alpha, beta, dt_s, limits)
    return step_arrays(state, alpha, beta, dt_s, limits)


def step_arrays(state: Arr, alpha: npt.ArrayLike, beta: npt.ArrayLike, dt_s: float,
                limits: Limits) -> tuple[Arr, Arr, Arr]:
    """``step`` on arrays of robots."""
    a, b = limit_inputs(state, np.asarray(alpha, float), np.asarray(beta, float), dt_s, limits)
    x, y, th, v, w = state.T
    # v and omega are linear in time over the step: at its middle and end they are known
    # exactly, so the stages of RK4 need only the heading
    v_mid, v_end = v + 0.5 * dt_s * a, v + dt_s * a
    w_mid, w_end = w + 0.5 * dt_s * b, w + dt_s * b
    c1, s1 = np.cos(th), np.sin(th)
    th2 = th + 0.5 * dt_s * w
    c2, s2 = np.cos(th2), np.sin(th2)
    th3 = th + 0.5 * dt_s * w_mid
    c3, s3 = np.cos(th3), np.sin(th3)
    th4 = th + dt_s * w_mid
    c4, s4 = np.cos(th4), np.sin(th4)
    k = dt_s / 6.0
    new = np.empty_like(state)
    new[:, X] = x + k * (v * c1 + 2 * (v_mid * c2) + 2 * (v_mid * c3) + v_end * c4)
    new[:, Y] = y + k * (v * s1 + 2 * (v_mid * s2) + 2 * (v_mid * s3) + v_end * s4)
    new[:, TH] = th + k * (w + 2 * w_mid + 2 * w_mid + w_end)
    new[:, V] = v_end                        # exact (and exactly at the bound)
    new[:, W] = w_end
    out = np.abs(new[:, TH]) >= math.pi      # wrap to (-pi, pi]; inside it is unchanged
    if out.any():
        new[out, TH] = [wrap_rad(t) for t in new[out, TH]]
    return new, a, b


def step_scalar(state: Arr, alpha: npt.ArrayLike, beta: npt.ArrayLike, dt_s: float,
                limits: Limits) -> tuple[Arr, Arr, Arr]:
    """``step`` robot by robot on Python floats: ``step_arrays``' operations in its order
    (the locals typed as floats: compiled, they are C doubles, the same IEEE operations)."""
    amax: float = limits.max_accel_mps2
    bmax: float = limits.max_angular_accel_radps2
    vmax: float = limits.max_speed_mps
    wmax: float = limits.max_omega_radps
    rows_in: list[list[float]] = state.tolist()
    al: list[float] = np.asarray(alpha, float).tolist()
    be: list[float] = np.asarray(beta, float).tolist()
    if len(al) != len(rows_in) or len(be) != len(rows_in):
        raise ValueError(f"{len(rows_in)} robots but {len(al)} alpha and {len(be)} beta")
    rows: list[tuple[float, float, float, float, float]] = []
    out_a: list[float] = []
    out_b: list[float] = []
    k: float = dt_s / 6.0
    h: float = 0.5 * dt_s
    pi: float = math.pi
    for i in range(len(rows_in)):
        row = rows_in[i]
        x: float = row[0]
        y: float = row[1]
        th: float = row[2]
        v: float = row[3]
        w: float = row[4]
        a0: float = min(max(al[i], -amax), amax)
        b0: float = min(max(be[i], -bmax), bmax)
        a: float = (min(max(v + a0 * dt_s, -vmax), vmax) - v) / dt_s
        b: float = (min(max(w + b0 * dt_s, -wmax), wmax) - w) / dt_s
        v_mid, v_end = v + h * a, v + dt_s * a
        w_mid, w_end = w + h * b, w + dt_s * b
        th2, th3, th4 = th + h * w, th + h * w_mid, th + dt_s * w_mid
        c1, s1 = math.cos(th), math.sin(th)
        c2, s2 = math.cos(th2), math.sin(th2)
        c3, s3 = math.cos(th3), math.sin(th3)
        c4, s4 = math.cos(th4), math.sin(th4)
        nth: float = th + k * (w + 2 * w_mid + 2 * w_mid + w_end)
        rows.append((x + k * (v * c1 + 2 * (v_mid * c2) + 2 * (v_mid * c3) + v_end * c4),
                     y + k * (v * s1 + 2 * (v_mid * s2) + 2 * (v_mid * s3) + v_end * s4),
                     wrap_rad(nth) if abs(nth) >= pi else nth, v_end, w_end))
        out_a.append(a)
        out_b.append(b)
    return (np.array(rows, dtype=float).reshape(len(rows), 5), np.array(out_a, dtype=float),
            np.array(out_b, dtype=float))
