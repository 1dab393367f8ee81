"""F_i and its rate F_i' in one pass: the resultant force of the potentials of
``zswarm.agents.potential`` (the package's one implementation of it) and its directional
derivative along the current velocities of the robot and of every robot it knows, by the
chain rule, term by term. Pure maths, plain floats.

Law (11) needs F' for phi' = (F x F') / |F|^2. A central difference takes three
evaluations of the whole field (and of the centroid estimate); this takes one, with the
derivative of each term beside it. Where a term has a kink (a repulsion's edge, an
occlusion's clamp) the derivative is the one-sided one of the side the robot is on; the
central difference blurred it over h. ``tests/test_force_rate.py`` checks F against the
term-by-term field of tests/reference_field.py to the bit and F' against a fine central
difference of it on random configurations.

Robots the range sensor sees (``near``, ``Observation.near``) and obstacles are taken as
still: the field reads only where they are.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from zswarm.agents import wmsr
from zswarm.agents.potential import log_cosh

if TYPE_CHECKING:
    from zswarm.agents.laws import Setup
    from zswarm.protocol.config import Obstacle
    from zswarm.protocol.kinematics import Kin

XYs = Mapping[int, Sequence[float]]     # {robot id: (x, y)} or {robot id: (vx, vy)}


def sight_weight_and_rate(ax: float, ay: float, bx: float, by: float, vax: float, vay: float,
                          vbx: float, vby: float, obstacles: Sequence[Obstacle],
                          robot_radius_m: float, occlusion_m: float) -> tuple[float, float]:
    """How much of an edge a..b is kept where obstacles stand in its line of sight, and its
    rate as a moves at (vax, vay) and b at (vbx, vby): 1 while the segment clears every
    obstacle's surface (inflated by a robot's radius) by ``occlusion_m`` or more, falling
    smoothly (3s^2 - 2s^3 of the clearance's share s) to 0 where it cuts an obstacle.
    Symmetric in a and b: both ends weaken an edge alike."""
    w, dw = 1.0, 0.0
    ex, ey = bx - ax, by - ay
    dex, dey = vbx - vax, vby - vay
    ee = ex * ex + ey * ey
    dee = 2.0 * (ex * dex + ey * dey)
    for o in obstacles:
        cx, cy = o.center_m
        if ee < 1e-18:
            t, dt = 0.0, 0.0
        else:
            num = (cx - ax) * ex + (cy - ay) * ey
            dnum = -vax * ex - vay * ey + (cx - ax) * dex + (cy - ay) * dey
            t = num / ee
            if t <= 0.0 or t >= 1.0:
                t, dt = min(1.0, max(0.0, t)), 0.0
            else:
                dt = (dnum * ee - num * dee) / (ee * ee)
        px, py = ax + t * ex - cx, ay + t * ey - cy
        dpx, dpy = vax + dt * ex + t * dex, vay + dt * ey + t * dey
        norm = math.sqrt(px * px + py * py)
        s = (norm - o.radius_m - robot_radius_m) / occlusion_m
        if s <= 0.0:
            return 0.0, 0.0
        if s < 1.0:
            ds = (px * dpx + py * dpy) / (norm * occlusion_m)
            g = s * s * (3.0 - 2.0 * s)
            dg = 6.0 * s * (1.0 - s) * ds
            w, dw = w * g, dw * g + w * dg
    return w, dw


def centroid_and_rate(setup: Setup, own: Sequence[float], vown: Sequence[float], others: XYs,
                      vel: XYs) -> tuple[float, float, float, float]:
    """The formation centroid a robot estimates (``zswarm.agents.laws.centroid_estimate``
    is this without its rate) and its rate (cx, cy, dcx, dcy): the mean of the positions
    known (not under ``safety.trust = "resilient"``, which reads no claim here); under a
    fixed slot frame the robot's own position less its slot's turned offset (its rate: the
    robot's own velocity); or with a patch of the formation the slot-aligned estimate
    (2-D Kabsch), whose rotation turns at d(atan2(cross, dot))."""
    xs = [float(own[0])] + [float(p[0]) for p in others.values()]
    ys = [float(own[1])] + [float(p[1]) for p in others.values()]
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    vxs = [vown[0]] + [vel[j][0] for j in others]
    vys = [vown[1]] + [vel[j][1] for j in others]
    dmx, dmy = sum(vxs) / n, sum(vys) / n
    if n >= setup.n_robots and not setup.trim_f:
        return mx, my, dmx, dmy
    if setup.frame_heading_rad is not None and setup.robot_id in setup.slots:
        slot_x, slot_y = setup.slots[setup.robot_id]
        fx, fy = setup.slot_centroid[0] - slot_x, setup.slot_centroid[1] - slot_y
        c, s = math.cos(setup.frame_heading_rad), math.sin(setup.frame_heading_rad)
        return (float(own[0]) + c * fx - s * fy, float(own[1]) + s * fx + c * fy,
                float(vown[0]), float(vown[1]))
    frame = setup.frame((setup.robot_id, *others))
    if frame is None:
        return mx, my, dmx, dmy
    qx, qy, qmx, qmy = frame
    cross = dot = dcross = ddot = 0.0
    for px, py, vx, vy, sx, sy in zip(xs, ys, vxs, vys, qx, qy, strict=False):
        px, py, sx, sy = px - mx, py - my, sx - qmx, sy - qmy
        vx, vy = vx - dmx, vy - dmy
        cross += sx * py - sy * px
        dot += sx * px + sy * py
        dcross += sx * vy - sy * vx
        ddot += sx * vx + sy * vy
    angle = math.atan2(cross, dot)
    r2 = cross * cross + dot * dot
    dangle = (dot * dcross - cross * ddot) / r2 if r2 > 0.0 else 0.0
    c, s = math.cos(angle), math.sin(angle)
    fx, fy = setup.slot_centroid[0] - qmx, setup.slot_centroid[1] - qmy
    return (mx + c * fx - s * fy, my + s * fx + c * fy,
            dmx + dangle * (-s * fx - c * fy), dmy + dangle * (c * fx - s * fy))


def _repulsion(k: float, reach: float, gap: float, dist: float, ddist: float) -> tuple[float, float]:
    """(m, m') of a cubic repulsion ``k u^2 / dist`` with u = (reach - gap) / reach."""
    u = (reach - gap) / reach
    du = -ddist / reach
    m = k * u * u / dist
    return m, k * (2.0 * u * du / dist - u * u * ddist / (dist * dist))


Acc = tuple[float, float, float, float, float]     # (Fx, Fy, Fx', Fy', this robot's share of W)


class _Sight:
    """The sight weights and rates of this robot's edges, each taken once (an edge and the
    triangles on it ask for the same one)."""

    def __init__(self, ox: float, oy: float, vox: float, voy: float, others: XYs, vel: XYs,
                 obstacles: Sequence[Obstacle], robot_radius_m: float, occlusion_m: float) -> None:
        self.ox, self.oy, self.vox, self.voy = ox, oy, vox, voy
        self.others, self.vel, self.obstacles = others, vel, obstacles
        self.robot_radius_m, self.occlusion_m = robot_radius_m, occlusion_m
        self.seen: dict[int, tuple[float, float]] = {}

    def of(self, j: int) -> tuple[float, float]:
        got = self.seen.get(j)
        if got is None:
            r, v = self.others[j], self.vel[j]
            got = self.seen[j] = sight_weight_and_rate(self.ox, self.oy, r[0], r[1], self.vox, self.voy,
                                                       v[0], v[1], self.obstacles, self.robot_radius_m,
                                                       self.occlusion_m)
        return got


def force_and_rate(setup: Setup, own: Sequence[float], vown: Sequence[float], others: XYs, vel: XYs, *,
                   near: Mapping[int, Kin] | None = None, formation: bool = True,
                   use_target: bool = True, found: dict[str, Any] | None = None
                   ) -> tuple[tuple[float, float], tuple[float, float]]:
    """(F, F') at the robot at ``own`` moving at ``vown``: others {id: (x, y)} the robots
    it knows, vel {id: (vx, vy)} their velocities, near the robots its range sensor sees
    (``Observation.near``), with this robot's ``setup`` (its desired distances, triangles,
    gains, target and obstacles). F is
    the package's one implementation of the field (pair, area, safety, target, obstacle
    terms, adding into one accumulator in that order; each minus the gradient of its
    potential in ``zswarm.agents.potential``); tests/reference_field.py writes it term by
    term and the tests hold the two equal to the bit. ``found`` gets the centroid estimate
    ("centroid") and the robot's share of the potential part of W (eq. 12, "potential"):
    half of each pair potential it is in, a third of each of its triangles' area potentials, half of each
    safety potential with a robot it knows, the target potential at its centroid estimate
    and its obstacle potentials, from the same distances as the force (the law adds the
    robot's own terms, ``zswarm.agents.control.law11``).

    The terms are summed in one accumulator: each term's function takes it and returns it
    added to (the reference field's additions in the same order)."""
    gains = setup.gains
    ox, oy = float(own[0]), float(own[1])
    vox, voy = float(vown[0]), float(vown[1])
    acc: Acc = (0.0, 0.0, 0.0, 0.0, 0.0)
    occ = gains.occlusion_m if setup.obstacles else 0.0
    sight = _Sight(ox, oy, vox, voy, others, vel, setup.obstacles, setup.robot_radius_m, occ)
    if setup.trim_f > 0:
        acc = _trimmed_terms(setup, ox, oy, vox, voy, others, vel, near, sight, formation)
    else:
        if formation:
            acc = _pair_terms(setup, ox, oy, vox, voy, others, vel, sight, acc)
            if gains.area_k > 0:
                acc = _triangle_terms(setup, setup.triangles, ox, oy, vox, voy, others, vel, sight, acc)
        if gains.safety_k > 0:
            acc = _safety_terms(setup, ox, oy, vox, voy, others, vel, near, acc)
    if use_target and gains.target_k > 0:
        acc = _target_term(setup, ox, oy, vown, others, vel, found, acc)
    acc = _obstacle_terms(setup, ox, oy, vox, voy, acc)
    fx, fy, dfx, dfy, w_share = acc
    if found is not None:
        found["potential"] = w_share
    return (fx, fy), (dfx, dfy)


def _pair_terms(setup: Setup, ox: float, oy: float, vox: float, voy: float, others: XYs, vel: XYs,
                sight: _Sight, acc: Acc) -> Acc:
    """Eq. (8)'s pair forces k asinh(|r| - d) r / |r| (times the edge's sight weight)."""
    fx, fy, dfx, dfy, w_share = acc
    k, occ = setup.gains.pair_k, sight.occlusion_m
    for j, d in setup.desired.items():
        r = others.get(j)
        if r is None:
            continue
        dx, dy = r[0] - ox, r[1] - oy
        wx, wy = vel[j][0] - vox, vel[j][1] - voy
        dist = math.hypot(dx, dy)
        q = dist - d
        a = math.asinh(q)
        w_share += 0.5 * k * (q * a - math.sqrt(q * q + 1.0) + 1.0)
        if dist > 1e-9:
            ddist = (dx * wx + dy * wy) / dist
            m = k * a / dist
            dm = k / dist * ddist * (1.0 / math.sqrt(1.0 + q * q) - a / dist)
            if occ > 0.0:
                sw, dsw = sight.of(j)
                m, dm = m * sw, dm * sw + m * dsw
            fx += m * dx
            fy += m * dy
            dfx += dm * dx + m * wx
            dfy += dm * dy + m * wy
    return fx, fy, dfx, dfy, w_share


def _triangle_terms(setup: Setup, triangles: Sequence[tuple[int, int, float, float]], ox: float,
                    oy: float, vox: float, voy: float, others: XYs, vel: XYs, sight: _Sight,
                    acc: Acc) -> Acc:
    """The area terms of the triangles (own, j, k) (times both edges' sight weights)."""
    fx, fy, dfx, dfy, w_share = acc
    ka, occ = setup.gains.area_k, sight.occlusion_m
    for j, kk, a_star, scale in triangles:
        rj, rk = others.get(j), others.get(kk)
        if rj is None or rk is None:
            continue
        vj, vk = vel[j], vel[kk]
        ajx, ajy, akx, aky = rj[0] - ox, rj[1] - oy, rk[0] - ox, rk[1] - oy
        wjx, wjy, wkx, wky = vj[0] - vox, vj[1] - voy, vk[0] - vox, vk[1] - voy
        area = 0.5 * (ajx * aky - akx * ajy)
        darea = 0.5 * (wjx * aky + ajx * wky - wkx * ajy - akx * wjy)
        w_share += ka * scale * log_cosh((area - a_star) / scale) / 3.0
        th = math.tanh((area - a_star) / scale)
        m = -ka * th * 0.5
        dm = -ka * 0.5 * (1.0 - th * th) * darea / scale
        if occ > 0.0:
            sj, dsj = sight.of(j)
            sk, dsk = sight.of(kk)
            m, dm = m * (sj * sk), dm * (sj * sk) + m * (dsj * sk + sj * dsk)
        gx, gy = rj[1] - rk[1], rk[0] - rj[0]            # grad_own A, times 2
        dgx, dgy = vj[1] - vk[1], vk[0] - vj[0]
        fx += m * gx
        fy += m * gy
        dfx += dm * gx + m * dgx
        dfy += dm * gy + m * dgy
    return fx, fy, dfx, dfy, w_share


def _safety_terms(setup: Setup, ox: float, oy: float, vox: float, voy: float, others: XYs,
                  vel: XYs, near: Mapping[int, Kin] | None, acc: Acc) -> Acc:
    """The safety repulsion from every robot it knows and every one its sensor sees
    (``near``, those as still); W counts the robots it knows, not those only sensed."""
    fx, fy, dfx, dfy, w_share = acc
    ks, reach = setup.gains.safety_k, setup.gains.safety_distance_m
    pts = [(r, vel[j]) for j, r in others.items()]
    known = len(pts)
    if near:
        pts += [((k.x_m, k.y_m), (0.0, 0.0)) for j, k in near.items() if j not in others]
    for n_pt, (r, v) in enumerate(pts):
        dx, dy = ox - r[0], oy - r[1]
        dist = math.hypot(dx, dy)
        if n_pt < known and dist < reach:
            w_share += 0.5 * (ks * reach / 3.0 * ((reach - dist) / reach) ** 3)
        if 1e-9 < dist < reach:
            wx, wy = vox - v[0], voy - v[1]
            m, dm = _repulsion(ks, reach, dist, dist, (dx * wx + dy * wy) / dist)
            fx += m * dx
            fy += m * dy
            dfx += dm * dx + m * wx
            dfy += dm * dy + m * wy
    return fx, fy, dfx, dfy, w_share


def _trimmed_terms(setup: Setup, ox: float, oy: float, vox: float, voy: float, others: XYs, vel: XYs,
                   near: Mapping[int, Kin] | None, sight: _Sight, formation: bool) -> Acc:
    """The neighbour terms under W-MSR (``safety.trust = "resilient"``, zswarm.agents.wmsr):
    each known neighbour's unit is its pair and safety terms and half of each of its
    triangles'; on each axis the ``setup.trim_f`` most extreme units on either side of 0 are
    dropped (a unit's rate goes with it), and the rest summed in the neighbours' order. The
    robots the sensor alone sees repel as ever (a measurement, not a claim)."""
    zero: Acc = (0.0, 0.0, 0.0, 0.0, 0.0)
    gains = setup.gains
    ids = list(others)
    units: dict[int, list[float]] = {}
    for j in ids:
        one = {j: others[j]}
        u = zero
        if formation:
            u = _pair_terms(setup, ox, oy, vox, voy, one, vel, sight, u)
        if gains.safety_k > 0:
            u = _safety_terms(setup, ox, oy, vox, voy, one, vel, {}, u)
        units[j] = list(u)
    if formation and gains.area_k > 0:
        for t in setup.triangles:
            if t[0] in units and t[1] in units:
                share = _triangle_terms(setup, (t,), ox, oy, vox, voy, others, vel, sight, zero)
                for j in t[:2]:
                    units[j] = [a + 0.5 * b for a, b in zip(units[j], share, strict=True)]
    keep_x = wmsr.kept([units[j][0] for j in ids], setup.trim_f)
    keep_y = wmsr.kept([units[j][1] for j in ids], setup.trim_f)
    fx = fy = dfx = dfy = w_share = 0.0
    for j, kx, ky in zip(ids, keep_x, keep_y, strict=True):
        unit = units[j]
        if kx:
            fx, dfx = fx + unit[0], dfx + unit[2]
        if ky:
            fy, dfy = fy + unit[1], dfy + unit[3]
        w_share += unit[4]
    acc: Acc = (fx, fy, dfx, dfy, w_share)
    if gains.safety_k > 0 and near:
        acc = _safety_terms(setup, ox, oy, vox, voy, {}, vel,
                            {j: k for j, k in near.items() if j not in others}, acc)
    return acc


def _target_term(setup: Setup, ox: float, oy: float, vown: Sequence[float], others: XYs, vel: XYs,
                 found: dict[str, Any] | None, acc: Acc) -> Acc:
    """The target's pull at the centroid estimate (``found["centroid"]``), through its rate."""
    cx, cy, dcx, dcy = centroid_and_rate(setup, (ox, oy), vown, others, vel)
    if found is not None:
        found["centroid"] = (cx, cy)
    return _target_pull(setup, cx, cy, dcx, dcy, acc)


def _target_pull(setup: Setup, cx: float, cy: float, dcx: float, dcy: float, acc: Acc) -> Acc:
    """The target's pull at (cx, cy) moving at (dcx, dcy)."""
    fx, fy, dfx, dfy, w_share = acc
    gains = setup.gains
    dx, dy = cx - setup.target[0], cy - setup.target[1]
    soft = gains.target_soft_m
    n2 = dx * dx + dy * dy + soft * soft
    n = math.sqrt(n2)
    w_share += gains.target_k * (n - soft)
    m = -gains.target_k / n
    dm = gains.target_k * (dx * dcx + dy * dcy) / (n2 * n)
    fx += m * dx
    fy += m * dy
    dfx += dm * dx + m * dcx
    dfy += dm * dy + m * dcy
    return fx, fy, dfx, dfy, w_share


def _obstacle_terms(setup: Setup, ox: float, oy: float, vox: float, voy: float, acc: Acc,
                    swirls: bool = True) -> Acc:
    """Each obstacle's repulsion and its swirl around it on this
    robot's side (``swirls``: False, the repulsion alone)."""
    fx, fy, dfx, dfy, w_share = acc
    gains, r_robot, target, swirl_about = setup.gains, setup.robot_radius_m, setup.target, setup.swirl_about
    ko, reach = gains.obstacle_k, gains.obstacle_influence_m
    swirl = gains.obstacle_swirl if swirls else 0.0
    for k_ob, o in enumerate(setup.obstacles):
        c = o.center_m
        dx, dy = ox - c[0], oy - c[1]
        dist = math.hypot(dx, dy)
        gap = dist - o.radius_m - r_robot
        if gap < reach:
            w_share += ko * reach / 3.0 * ((reach - gap) / reach) ** 3
        if gap < reach and dist > 1e-9:
            m, dm = _repulsion(ko, reach, gap, dist, (dx * vox + dy * voy) / dist)
            fx += m * dx
            fy += m * dy
            dfx += dm * dx + m * vox
            dfy += dm * dy + m * voy
            if swirl > 0.0:
                sx, sy = swirl_about[k_ob] if swirl_about else c
                tx, ty = target[0] - sx, target[1] - sy
                sign = swirl if tx * (oy - sy) - ty * (ox - sx) >= 0.0 else -swirl
                side, dside = sign * m, sign * dm
                fx += side * dy
                fy -= side * dx
                dfx += dside * dy + side * voy
                dfy -= dside * dx + side * vox
    return fx, fy, dfx, dfy, w_share


def leader_force_and_rate(setup: Setup, own: Sequence[float], vown: Sequence[float]
                          ) -> tuple[tuple[float, float], tuple[float, float]]:
    """(F, F') of the formation leader's field (``zswarm.agents.lphi.leader_law``): the
    target's pull at its own position and the obstacles' push with their swirl."""
    ox, oy, vox, voy = float(own[0]), float(own[1]), float(vown[0]), float(vown[1])
    acc: Acc = (0.0, 0.0, 0.0, 0.0, 0.0)
    if setup.gains.target_k > 0:
        acc = _target_pull(setup, ox, oy, vox, voy, acc)
    fx, fy, dfx, dfy, _ = _obstacle_terms(setup, ox, oy, vox, voy, acc)
    return (fx, fy), (dfx, dfy)


def follower_force_and_rate(setup: Setup, own: Sequence[float], lead: Sequence[float] | None,
                            l_m: float, phi_rad: float, others: XYs, vel: XYs
                            ) -> tuple[tuple[float, float], tuple[float, float]]:
    """(F, F') of a leader-follower follower's field near an obstacle
    (``zswarm.agents.laws.combined``): the pull of its reference point (``lphi_d_m``
    ahead) toward its slot, ``l_m`` and ``phi_rad`` from its leader (eq. 6-7 with d = 0),
    the safety repulsion of every robot it knows and the obstacles' repulsion (no swirl).
    ``own`` and ``lead``: (x, y, theta, v, omega); F' along every robot's current arc."""
    gains = setup.gains
    x, y, th, v, w = (float(c) for c in own)
    c, s = math.cos(th), math.sin(th)
    vox, voy = v * c, v * s
    acc: Acc = (0.0, 0.0, 0.0, 0.0, 0.0)
    if lead is not None:
        lx, ly, lth, lv, lw = (float(q) for q in lead)
        a = lth + phi_rad
        d = gains.lphi_d_m
        dx = lx + l_m * math.cos(a) - (x + d * c)
        dy = ly + l_m * math.sin(a) - (y + d * s)
        wx = lv * math.cos(lth) - l_m * lw * math.sin(a) - (vox - d * w * s)
        wy = lv * math.sin(lth) + l_m * lw * math.cos(a) - (voy + d * w * c)
        dist = math.hypot(dx, dy)
        if dist > 1e-9:
            k, q = gains.pair_k, math.asinh(dist)
            ddist = (dx * wx + dy * wy) / dist
            m = k * q / dist
            dm = k / dist * ddist * (1.0 / math.sqrt(1.0 + dist * dist) - q / dist)
            acc = (m * dx, m * dy, dm * dx + m * wx, dm * dy + m * wy, 0.0)
    if gains.safety_k > 0:
        acc = _safety_terms(setup, x, y, vox, voy, others, vel, {}, acc)
    fx, fy, dfx, dfy, _ = _obstacle_terms(setup, x, y, vox, voy, acc, swirls=False)
    return (fx, fy), (dfx, dfy)
