"""`zswarm report RUN_DIR`: paper-style figures from a run's files, into RUN_DIR/figures/.

- trajectories.png: paths, obstacles, target, formation snapshots at round times (labelled),
  robot discs to scale with their headings, start and end marks, collision and lost-robot
  markers (paper Figs. 5, 7, 8)
- orientation_error.png: e_i against time while |F_i| is above the dead band (Fig. 6),
  unwrapped (a turn through +-pi is not a vertical line)
- lphi_error.png (leader-follower laws): |l - l_d| and |phi - phi_d| of every follower
- formation_error.png: each desired edge's |r_ij| - d_ij against time
- links.png: the poses' delivered share against distance (zswarm.views.links_figure)
- lyapunov.png (potential law only: eq. 12 is law 11's Lyapunov function, not the
  leader-follower laws'): W of eq. (12) recomputed exactly from the trajectory (each pair once,
  target and obstacle potentials added), with its largest rise between ticks

Each figure is written as PNG and as SVG (vector, text kept as text, for papers).
"""
from __future__ import annotations

import json
import os
import sys
from collections import defaultdict

import numpy as np

from zswarm.protocol import formation
from zswarm.protocol import scenario as scn
from zswarm.world.record import read_trajectory

FIG_DPI = 120
SNAPSHOT_STEPS_S = (1, 2, 5, 10, 15, 20, 30, 60, 120, 300, 600)


def snapshot_times(duration_s: float, most: int = 7) -> list[float]:
    """Round times for formation snapshots: the smallest round step that gives at most
    ``most`` of them over [0, duration_s], the start and end included."""
    step = next((s for s in SNAPSHOT_STEPS_S if duration_s / s <= most - 1), SNAPSHOT_STEPS_S[-1])
    times = [k * step for k in range(int(duration_s // step) + 1)]
    if duration_s - times[-1] > 0.25 * step:
        times.append(duration_s)
    return times
FIG_SIZE_IN = (8.0, 6.0)


def _load(run_dir):
    sc = scn.load(os.path.join(run_dir, "scenario.toml"))
    traj = read_trajectory(os.path.join(run_dir, "trajectory.csv"))
    diag_path = os.path.join(run_dir, "diagnostics.csv")
    diag = read_trajectory(diag_path) if os.path.exists(diag_path) else []
    return sc, traj, diag


def _series(rows):
    """{robot_id: {column: np.array}} in tick order."""
    by = defaultdict(list)
    for r in rows:
        by[r["robot_id"]].append(r)
    return {rid: {k: np.array([r[k] for r in rs]) for k in rs[0] if k != "mode"}
            for rid, rs in sorted(by.items())}


def lyapunov(sc, traj, diag) -> tuple[np.ndarray, np.ndarray]:
    """(ticks, W) of eq. (12) with the potentials of zswarm.agents.potential."""
    from zswarm.agents import potential as pot
    from zswarm.protocol.config import gains_of, obstacles_of
    g = gains_of(sc)
    obstacles = obstacles_of(sc)
    edges = formation.edges(sc)
    tris = formation.area_triangles(sc)
    d_by = {(r["tick"], r["robot_id"]): r for r in diag}
    by_tick = defaultdict(dict)
    for r in traj:
        by_tick[r["tick"]][r["robot_id"]] = r
    ticks, w = [], []
    for tick in sorted(by_tick):
        rows = by_tick[tick]
        pos = {rid: (r["x_m"], r["y_m"]) for rid, r in rows.items()}
        total = pot.potential_energy(pos, edges, target=sc["target"]["position_m"],
                                     obstacles=obstacles, gains=g,
                                     robot_radius_m=sc["robot"]["radius_m"], triangles=tris)
        for rid, r in rows.items():
            d = d_by.get((tick, rid))
            e = d["e_rad"] if d else 0.0
            pd = d["phi_dot_radps"] if d else 0.0
            total += 0.5 * g.k2 * e * e + 0.5 * (r["omega_radps"] - pd) ** 2 + 0.5 * r["v_mps"] ** 2
        ticks.append(tick)
        w.append(total)
    return np.array(ticks), np.array(w)


def _unwrapped(angle_rad: np.ndarray) -> np.ndarray:
    """An angle series without its +-pi jumps (np.unwrap over the values it has)."""
    out = np.array(angle_rad, dtype=float)
    ok = ~np.isnan(out)
    if ok.any():
        out[ok] = np.unwrap(out[ok])
    return out


def _summary(run_dir: str) -> dict:
    try:
        with open(os.path.join(run_dir, "summary.json"), encoding="utf-8") as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return {}


def lphi_figure(plt, sc, ser, save, colors) -> None:
    """|l - l_d| and |phi - phi_d| of every follower against time (leader-follower laws)."""
    from zswarm.protocol import geometry
    d_m = sc["gains"]["lphi_d_m"]
    fig, (ax_l, ax_p) = plt.subplots(2, 1, figsize=FIG_SIZE_IN, sharex=True)
    for k, f in enumerate(sc["formation"]["followers"]):
        lead, fol = ser.get(f["leader"]), ser.get(f["id"])
        if lead is None or fol is None:
            continue
        n = min(len(lead["x_m"]), len(fol["x_m"]))
        lp = np.array([geometry.l_phi(lead["x_m"][t], lead["y_m"][t], lead["theta_rad"][t], fol["x_m"][t],
                                      fol["y_m"][t], fol["theta_rad"][t], d_m) for t in range(n)])
        phi_err = np.abs(np.array([geometry.wrap_rad(p - f["phi_rad"]) for p in lp[:, 1]]))
        c = colors[(k + 1) % len(colors)]
        ax_l.plot(fol["t_s"][:n], np.abs(lp[:, 0] - f["l_m"]), color=c, lw=1.2,
                  label=f"Robot{f['id']} behind Robot{f['leader']}")
        ax_p.plot(fol["t_s"][:n], phi_err, color=c, lw=1.2)
    ax_l.set_ylabel("|l - l_d| (m)")
    ax_p.set_ylabel("|phi - phi_d| (rad)")
    ax_p.set_xlabel("time (s)")
    ax_l.set_title("leader-follower errors of every follower")
    for ax in (ax_l, ax_p):
        ax.grid(True, alpha=0.3)
    ax_l.legend(fontsize=8)
    fig.tight_layout()
    save(fig, "lphi_error.png")


FORMATS = ("png", "pdf", "svg")       # vector formats keep their text as text
DEFAULT_FORMATS = ("png", "svg")


def parse_formats(text: str) -> tuple[str, ...]:
    """"png,pdf,svg" as a tuple; ValueError naming a format we do not write."""
    asked = tuple(dict.fromkeys(f.strip().lower().lstrip(".") for f in text.split(",") if f.strip()))
    wrong = [f for f in asked if f not in FORMATS]
    if wrong or not asked:
        raise ValueError(f"unknown figure format {wrong[0]!r} (known: {', '.join(FORMATS)})"
                         if wrong else f"no figure format given (known: {', '.join(FORMATS)})")
    return asked


MAX_LEGEND_ROBOTS = 10      # more robots than this: a colour map and its colour bar


def robot_colours(plt, ids: list[int]):
    """One colour per robot (in ``ids``' order) and, for more than MAX_LEGEND_ROBOTS, the
    colour map's scale for a colour bar (None otherwise: a legend names each robot)."""
    if len(ids) <= MAX_LEGEND_ROBOTS:
        cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        return [cycle[k % len(cycle)] for k in range(len(ids))], None
    import matplotlib as mpl
    cmap = mpl.colormaps["viridis"]
    norm = mpl.colors.Normalize(vmin=min(ids), vmax=max(ids))
    return [cmap(norm(r)) for r in ids], mpl.cm.ScalarMappable(norm=norm, cmap=cmap)


def colour_bar(fig, ax, scale) -> None:
    """The robots' colour bar, when they have one."""
    if scale is not None:
        fig.colorbar(scale, ax=ax, label="robot id", fraction=0.04, pad=0.02)


def speed_figure(plt, motion: dict, ser, save, colors, scale) -> None:
    """Each robot's speed against time, the reversals (v < 0) shaded, with the summary's
    motion figures (path length, reversals, largest jerk) in the legend."""
    fig, ax = plt.subplots(figsize=FIG_SIZE_IN)
    many = scale is not None
    for k, (rid, r) in enumerate(ser.items()):
        t, v = r["t_s"], r["v_mps"]
        key = str(rid)
        label = None if many else f"Robot{rid}" + (
            f": {motion['path_length_m'][key]:.1f} m, {motion['reversals'][key]} reversals, "
            f"jerk <= {motion['max_jerk_mps3'][key]:.1f} m/s^3" if motion else "")
        ax.plot(t, v, color=colors[k % len(colors)], lw=0.8 if many else 1.2, label=label)
        ax.fill_between(t, v, 0.0, where=v < 0, color=colors[k % len(colors)], alpha=0.3)
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("speed v (m/s)")
    ax.set_title("speed; below zero: reversals" + (
        f" ({sum(motion['reversals'].values())} episodes in all)" if motion else ""))
    ax.grid(True, alpha=0.3)
    if not many:
        ax.legend(fontsize=8)
    colour_bar(fig, ax, scale)
    fig.tight_layout()
    save(fig, "speed.png")


def write_figures(run_dir: str, formats=DEFAULT_FORMATS) -> dict:
    """Every figure of the run in each of ``formats`` (FORMATS); ``figures`` in the
    result names them by their PNG name."""
    from zswarm.views.mpl import plt, text_fonts
    sc, traj, diag = _load(run_dir)
    out_dir = os.path.join(run_dir, "figures")
    os.makedirs(out_dir, exist_ok=True)
    ser = _series(traj)
    dser = _series(diag) if diag else {}
    dt = sc["dt_s"]
    colors, scale = robot_colours(plt, list(ser))
    many = scale is not None
    written = {}

    def save(fig, name):
        for suffix in ("." + f for f in formats):
            path = os.path.join(out_dir, name[:-4] + suffix)
            tmp = path + ".tmp" + suffix
            with text_fonts():
                fig.savefig(tmp, dpi=FIG_DPI)
            os.replace(tmp, path)
        plt.close(fig)
        written[name] = os.path.join(out_dir, name)

    # trajectories
    fig, ax = plt.subplots(figsize=FIG_SIZE_IN)
    for k, (rid, s) in enumerate(ser.items()):
        ax.plot(s["x_m"], s["y_m"], color=colors[k % len(colors)], lw=1.0 if many else 1.5,
                label=None if many else f"Robot{rid}")
        ax.plot(s["x_m"][0], s["y_m"][0], "o", color=colors[k % len(colors)], ms=5)
    for i, o in enumerate(sc["obstacles"]):
        ax.add_patch(plt.Circle(o["center_m"], o["radius_m"], color="0.35", alpha=0.6,
                                label="Obstacle" if i == 0 else None))
        ax.add_patch(plt.Circle(o["center_m"], o["radius_m"] + sc["gains"]["obstacle_influence_m"]
                                + sc["robot"]["radius_m"], fill=False, ls=":", color="0.5",
                                label="influence region" if i == 0 else None))
    tx, ty = sc["target"]["position_m"]
    ax.plot(tx, ty, "*", color="crimson", ms=14, label="Target")
    n_ticks = min(len(s["x_m"]) for s in ser.values())
    ids = list(ser)
    edges = formation.edges(sc)
    radius = sc["robot"]["radius_m"]
    times = snapshot_times((n_ticks - 1) * dt)
    for t in times:
        snap = min(n_ticks - 1, int(round(t / dt)))
        for i, j, _ in edges:
            if i in ser and j in ser:
                ax.plot([ser[i]["x_m"][snap], ser[j]["x_m"][snap]],
                        [ser[i]["y_m"][snap], ser[j]["y_m"][snap]], color="0.2", lw=0.8, alpha=0.6)
        for k, rid in enumerate(ids):
            x, y, th = ser[rid]["x_m"][snap], ser[rid]["y_m"][snap], ser[rid]["theta_rad"][snap]
            ax.add_patch(plt.Circle((x, y), radius, color=colors[k % len(colors)], alpha=0.55, lw=0))
            ax.annotate("", xy=(x + 2.5 * radius * np.cos(th), y + 2.5 * radius * np.sin(th)), xytext=(x, y),
                        arrowprops=dict(arrowstyle="-|>", color=colors[k % len(colors)], lw=0.8))
        cx = np.mean([ser[r]["x_m"][snap] for r in ids])
        cy = np.mean([ser[r]["y_m"][snap] for r in ids])
        ax.annotate(f"t = {t:.4g} s", (cx, cy), xytext=(0, -14), textcoords="offset points",
                    ha="center", fontsize=7, color="0.25")
    for k, rid in enumerate(ids):                      # start: open square, end: filled circle
        ax.plot(ser[rid]["x_m"][0], ser[rid]["y_m"][0], "s", mfc="none", color=colors[k % len(colors)],
                ms=7, label="start" if k == 0 else None)
        ax.plot(ser[rid]["x_m"][-1], ser[rid]["y_m"][-1], "o", color=colors[k % len(colors)], ms=6,
                label="end" if k == 0 else None)
    for a in sc.get("attacks", []):                    # a compromised host's lie: its path then
        s = ser.get(a["robot"])
        if s is None:
            continue
        first = min(n_ticks, int(round(a["start_s"] / dt)))
        last = n_ticks if a.get("end_s") is None else min(n_ticks, int(round(a["end_s"] / dt)))
        ax.plot(s["x_m"][first:last], s["y_m"][first:last], color="crimson", lw=2.5, ls="--",
                alpha=0.8, zorder=5, label=f"Robot{a['robot']} lying ({a['kind']})")
    marked = False                                     # where the safety filter acted
    for rid in ids:
        d = dser.get(rid)
        if d is None or "filter" not in d:
            continue
        acted = d["tick"][np.nan_to_num(d["filter"]) >= 1].astype(int)
        acted = acted[acted < n_ticks]
        if len(acted):
            ax.plot(ser[rid]["x_m"][acted], ser[rid]["y_m"][acted], ".", color="darkorange",
                    ms=2.5, alpha=0.7, label=None if marked else "safety filter acted")
            marked = True
    summary = _summary(run_dir)
    marked = False
    for c in summary.get("collisions", []):
        snap = min(n_ticks - 1, int(c["tick"]))
        for rid in c["robots"]:
            if rid in ser:
                ax.plot(ser[rid]["x_m"][snap], ser[rid]["y_m"][snap], "x", color="red", ms=11, mew=2.5,
                        label=None if marked else "collision")
                marked = True
    for k, lost in enumerate(summary.get("lost_robots", [])):
        rid, snap = lost.get("robot"), min(n_ticks - 1, int(lost.get("tick", 0)))
        if rid in ser:
            ax.plot(ser[rid]["x_m"][snap], ser[rid]["y_m"][snap], "X", color="black", ms=11,
                    label="robot lost" if k == 0 else None)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{sc['name']}: trajectories; formation at round times, discs to scale")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    colour_bar(fig, ax, scale)
    fig.tight_layout()
    save(fig, "trajectories.png")

    # orientation errors (Fig. 6)
    if dser:
        fig, ax = plt.subplots(figsize=FIG_SIZE_IN)
        for k, (rid, d) in enumerate(dser.items()):
            e = np.where(d["active"] > 0, _unwrapped(d["e_rad"]), np.nan)
            ax.plot(d["tick"] * dt, e, color=colors[k % len(colors)], lw=0.8 if many else 1.2,
                    label=None if many else f"Robot{rid}")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("orientation error e_i (rad)")
        ax.set_title("orientation error while |F_i| is above the dead band")
        ax.grid(True, alpha=0.3)
        if many:
            colour_bar(fig, ax, scale)
        else:
            ax.legend()
        fig.tight_layout()
        save(fig, "orientation_error.png")

    if formation.leader_follower_law(sc["formation"]):
        lphi_figure(plt, sc, ser, save, colors)

    speed_figure(plt, _summary(run_dir).get("motion"), ser, save, colors, scale)
    from zswarm.views.links_figure import links_figure
    links_figure(plt, run_dir, sc, save)

    # formation error
    fig, ax = plt.subplots(figsize=FIG_SIZE_IN)
    for i, j, d in edges:
        err = np.hypot(ser[i]["x_m"][:n_ticks] - ser[j]["x_m"][:n_ticks],
                       ser[i]["y_m"][:n_ticks] - ser[j]["y_m"][:n_ticks]) - d
        ax.plot(ser[i]["t_s"][:n_ticks], err, lw=0.6 if many else 1.2,
                label=None if many else f"edge {i}-{j} (d = {d:.2f} m)")
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("|r_ij| - d_ij (m)")
    ax.set_title("formation error per desired edge" + (f" ({len(edges)} edges)" if many else ""))
    ax.grid(True, alpha=0.3)
    if not many:
        ax.legend()
    fig.tight_layout()
    save(fig, "formation_error.png")

    # Lyapunov candidate: eq. (12) is the Lyapunov function of law (11) only; for the
    # leader-follower laws it is not theirs, and a figure of it would read as a broken one
    if formation.leader_follower_law(sc["formation"]):
        findings = {"figures": sorted(written), "lyapunov": None,
                    "lyapunov_why_not": "eq. (12) is law (11)'s Lyapunov function, not the "
                                        f"{sc['formation']['law']} law's"}
        for f in FORMATS:
            stale = os.path.join(out_dir, "lyapunov." + f)
            if os.path.exists(stale):
                os.unlink(stale)
        with open(os.path.join(out_dir, "report.json"), "w", encoding="utf-8") as fh:
            json.dump(findings, fh, indent=2)
        return findings
    ticks, w = lyapunov(sc, traj, diag)
    rises = np.diff(w)
    max_rise = float(rises.max()) if len(rises) else 0.0
    fig, ax = plt.subplots(figsize=FIG_SIZE_IN)
    ax.plot(ticks * dt, w, lw=1.5, color="k")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("W")
    ax.set_yscale("symlog", linthresh=1e-2)
    ax.set_title(f"Lyapunov candidate W (eq. 12): largest rise per tick {max_rise:.3g}, "
                 f"{int((rises > 1e-9).sum())} of {len(rises)} ticks rise")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    save(fig, "lyapunov.png")
    findings = {"figures": sorted(written), "lyapunov_max_rise": max_rise,
                "lyapunov_rising_ticks": int((rises > 1e-9).sum()), "ticks": int(len(rises))}
    with open(os.path.join(out_dir, "report.json"), "w", encoding="utf-8") as fh:
        json.dump(findings, fh, indent=2)
    return findings


def main(run_dir: str, formats=DEFAULT_FORMATS) -> int:
    for name in ("scenario.toml", "trajectory.csv"):
        if not os.path.exists(os.path.join(run_dir, name)):
            print(f"zswarm: error: {run_dir} is not a run directory (no {name})", file=sys.stderr)
            return 2
    found = write_figures(run_dir, formats)
    for name in found["figures"]:
        for f in formats:
            print(os.path.join(run_dir, "figures", name[:-4] + "." + f))
    if found.get("lyapunov", True) is None:
        print(f"Lyapunov W: not drawn ({found['lyapunov_why_not']})")
        return 0
    print(f"Lyapunov W: largest rise per tick {found['lyapunov_max_rise']:.3g} "
          f"({found['lyapunov_rising_ticks']} of {found['ticks']} ticks rise)")
    return 0
