"""`zswarm report RUN_DIR`: paper-style figures from a run's files, into RUN_DIR/figures/.

- trajectories.png: paths, obstacles, target and formation snapshots (paper Figs. 5, 7, 8)
- orientation_error.png: e_i against ticks while |F_i| is above the dead band (Fig. 6)
- formation_error.png: each desired edge's |r_ij| - d_ij against time
- lyapunov.png (potential law only: eq. 12 is law 11's Lyapunov function, not the
  leader-follower laws'): W of eq. (12) recomputed exactly from the trajectory (each pair once,
  target and obstacle potentials added), with its largest rise between ticks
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


def write_figures(run_dir: str) -> dict:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    sc, traj, diag = _load(run_dir)
    out_dir = os.path.join(run_dir, "figures")
    os.makedirs(out_dir, exist_ok=True)
    ser = _series(traj)
    dser = _series(diag) if diag else {}
    dt = sc["dt_s"]
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    written = {}

    def save(fig, name):
        path = os.path.join(out_dir, name)
        tmp = path + ".tmp.png"
        fig.savefig(tmp, dpi=FIG_DPI)
        plt.close(fig)
        os.replace(tmp, path)
        written[name] = path

    # trajectories
    fig, ax = plt.subplots(figsize=FIG_SIZE_IN)
    for k, (rid, s) in enumerate(ser.items()):
        ax.plot(s["x_m"], s["y_m"], color=colors[k % len(colors)], lw=1.5, label=f"Robot{rid}")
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
    for snap in np.linspace(0, n_ticks - 1, 6).astype(int):
        for i, j, _ in edges:
            ax.plot([ser[i]["x_m"][snap], ser[j]["x_m"][snap]], [ser[i]["y_m"][snap], ser[j]["y_m"][snap]],
                    color="0.2", lw=0.8, alpha=0.6)
        for k, rid in enumerate(ids):
            ax.plot(ser[rid]["x_m"][snap], ser[rid]["y_m"][snap], "o", color=colors[k % len(colors)], ms=4)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{sc['name']}: trajectories, formation every {(n_ticks - 1) * dt / 5:.1f} s")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    save(fig, "trajectories.png")

    # orientation errors (Fig. 6)
    if dser:
        fig, ax = plt.subplots(figsize=FIG_SIZE_IN)
        for k, (rid, d) in enumerate(dser.items()):
            e = np.where(d["active"] > 0, d["e_rad"], np.nan)
            ax.plot(d["tick"], e, color=colors[k % len(colors)], lw=1.2, label=f"Robot{rid}")
        ax.set_xlabel("iterations (ticks)")
        ax.set_ylabel("orientation error e_i (rad)")
        ax.set_title("orientation error while |F_i| is above the dead band")
        ax.grid(True, alpha=0.3)
        ax.legend()
        fig.tight_layout()
        save(fig, "orientation_error.png")

    # formation error
    fig, ax = plt.subplots(figsize=FIG_SIZE_IN)
    for i, j, d in edges:
        err = np.hypot(ser[i]["x_m"][:n_ticks] - ser[j]["x_m"][:n_ticks],
                       ser[i]["y_m"][:n_ticks] - ser[j]["y_m"][:n_ticks]) - d
        ax.plot(ser[i]["t_s"][:n_ticks], err, lw=1.2, label=f"edge {i}-{j} (d = {d:.2f} m)")
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("|r_ij| - d_ij (m)")
    ax.set_title("formation error per desired edge")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    save(fig, "formation_error.png")

    # Lyapunov candidate: eq. (12) is the Lyapunov function of law (11) only; for the
    # leader-follower laws it is not theirs, and a figure of it would read as a broken one
    if formation.leader_follower_law(sc["formation"]):
        findings = {"figures": sorted(written), "lyapunov": None,
                    "lyapunov_why_not": "eq. (12) is law (11)'s Lyapunov function, not the "
                                        f"{sc['formation']['law']} law's"}
        stale = os.path.join(out_dir, "lyapunov.png")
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


def main(run_dir: str) -> int:
    for name in ("scenario.toml", "trajectory.csv"):
        if not os.path.exists(os.path.join(run_dir, name)):
            print(f"zswarm: error: {run_dir} is not a run directory (no {name})", file=sys.stderr)
            return 2
    found = write_figures(run_dir)
    for name in found["figures"]:
        print(os.path.join(run_dir, "figures", name))
    if found.get("lyapunov", True) is None:
        print(f"Lyapunov W: not drawn ({found['lyapunov_why_not']})")
        return 0
    print(f"Lyapunov W: largest rise per tick {found['lyapunov_max_rise']:.3g} "
          f"({found['lyapunov_rising_ticks']} of {found['ticks']} ticks rise)")
    return 0
