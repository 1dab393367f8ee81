"""What `zswarm run` prints of a finished run's summary.json: a few lines a newcomer can
read (status, collisions, errors, the filter's work, motion, files)."""
from __future__ import annotations

import os


def summary_text(s: dict, run_dir: str) -> str:
    """The lines, joined."""
    status = s.get("status", "?")
    lines = [f"status: {status}"]
    if s.get("arrived"):
        lines[0] += f" (arrived at t = {s['arrival_time_s']:.2f} s)"
    elif status == "stalled" and s.get("reason"):
        lines[0] += f" ({s['reason']})"
    if "ticks" in s:
        lines.append(f"ticks: {s['ticks']}  sim time: {s.get('sim_time_s', 0):.2f} s  "
                     f"wall time: {s.get('wall_time_s', 0):.2f} s")
    cols = s.get("collisions", [])
    if cols:
        lines.append(f"collisions: {len(cols)}")
        for c in cols[:5]:
            who = (f"robots {c['robots'][0]} and {c['robots'][1]}" if c["kind"] == "robot-robot"
                   else f"robot {c['robots'][0]} hit obstacle {c['obstacle']}")
            lines.append(f"  t = {c['t_s']:.2f} s  {c['kind']}: {who}")
    elif "collisions" in s:
        lines.append("collisions: none")
    if s.get("formation_error_final_m") is not None:
        lines.append(f"formation error: final {s['formation_error_final_m']:.4f} m, "
                     f"rms {s.get('formation_error_rms_m', 0):.4f} m")
    if s.get("shape_error_final_m") is not None:
        mirror = s.get("mirror_shape_error_final_m")
        if mirror is not None and mirror + 0.05 < s["shape_error_final_m"]:
            if s.get("reflection") == "allow":     # what the paper's law may do: said calmly
                line = (f"shape: the mirror image of the slot order (within {mirror:.4f} m), "
                        "which distances alone allow; formation.reflection = \"allow\" as in "
                        "the paper")
            else:
                line = (f"shape error: final {s['shape_error_final_m']:.4f} m (the mirror image "
                        f"of the slots fits within {mirror:.4f} m: formation.reflection = "
                        "\"forbid\" did not rule it out)")
        else:
            line = f"shape error: final {s['shape_error_final_m']:.4f} m"
        lines.append(line)
    filt = s.get("safety_filter")
    if filt:
        changed = sum(v["active_share"] for v in filt.values()) / len(filt)
        infeasible = sum(v["infeasible_ticks"] for v in filt.values())
        lines.append(f"safety filter: changed {100 * changed:.1f} % of commands, "
                     f"{infeasible} relaxed ticks (no command kept every row: the least violation)")
    if s.get("min_obstacle_clearance_m") is not None:
        lines.append(f"min obstacle clearance: {s['min_obstacle_clearance_m']:.3f} m  "
                     f"min pair distance: {s.get('min_pair_distance_m') or 0:.3f} m")
    motion = s.get("motion")
    if motion:
        paths = list(motion["path_length_m"].values())
        backs = {r: n for r, n in motion["reversals"].items() if n}
        if len(backs) > 4:            # a large swarm: one line, the details in summary.json
            worst = min(backs, key=lambda r: motion["min_speed_mps"][r])
            said = (f"{len(backs)} of {len(motion['reversals'])} robots, {sum(backs.values())} "
                    f"episodes, down to {motion['min_speed_mps'][worst]:.2f} m/s (robot {worst})")
        else:
            said = ", ".join(f"robot {r} {n}x (to {motion['min_speed_mps'][r]:.2f} m/s)"
                             for r, n in backs.items()) if backs else "none"
        lines.append(f"motion: path {min(paths):.1f}-{max(paths):.1f} m, max jerk "
                     f"{max(motion['max_jerk_mps3'].values()):.1f} m/s^3, reversals: " + said)
    for rid, e in (s.get("lphi_error_final") or {}).items():
        lines.append(f"  follower {rid}: |l - l_d| = {e['l_error_m']:.3f} m, "
                     f"|phi - phi_d| = {e['phi_error_rad']:.3f} rad")
    replay = s.get("replay")
    if replay and not replay.get("complete", True):
        held = replay.get("last_tick")
        lines.append(f"replay: incomplete: {replay.get('reason')}; replay.rrd holds ticks up to "
                     f"{'none' if held is None else held} (the run itself is whole)")
    for lost in s.get("lost_robots", []):
        lines.append(f"robot {lost['robot']} lost at t = {lost['t_s']:.2f} s ({lost['reason']})")
    lines.append(f"files: {shown_path(run_dir)}")
    return "\n".join(lines)


def shown_path(path: str) -> str:
    """A path as a user reads it: relative to the working directory when it lies below it
    (``runs/paper_potential``), else absolute."""
    rel = os.path.relpath(path)
    return path if rel == ".." or rel.startswith(".." + os.sep) else rel
