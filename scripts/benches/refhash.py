"""`python -m zswarm.benches.refhash [--json FILE]`: the sha256 of trajectory.csv of the reference
cases, each run in this process (``zswarm.centralized``: the bytes a distributed lockstep
run gives too), with the figures the paper's claims are read from.

A change that moves trajectory bytes records these in its commit, with what moved and by
how much (``--json`` keeps them to compare against the run before the change).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile

# (name, scenario file, --set overrides): the paper's three, the default swarms, and the
# fault layer's paths (loss, delay with jitter and reorder, noise)
CASES = (
    ("paper_potential", "paper_potential.toml", []),
    ("paper_lphi_only", "paper_lphi_only.toml", []),
    ("paper_leader_follower", "paper_leader_follower.toml", []),
    ("swarm_10", "swarm_10.toml", []),
    ("scattered_12", "scattered_12.toml", []),
    ("paper_potential_loss", "paper_potential.toml", ["network.loss=0.2"]),
    ("paper_potential_delay", "paper_potential.toml",
     ["network.delay_ms=200", "network.jitter_ms=80", "network.reorder=true"]),
    ("swarm_10_noise", "swarm_10.toml",
     ["network.noise_position_m=0.02", "network.noise_heading_rad=0.01", "network.loss=0.1"]),
)


def reference(name: str, file: str, sets: list[str], scenarios_dir: str,
              keep: str | None = None) -> dict:
    from zswarm import centralized
    from zswarm.protocol import scenario as scn
    sc = scn.load(os.path.join(scenarios_dir, file), sets)
    with tempfile.TemporaryDirectory(prefix="zswarm-ref-") as out:
        s = centralized.write_run(sc, out)
        with open(os.path.join(out, "trajectory.csv"), "rb") as fh:
            data = fh.read()
        digest = hashlib.sha256(data).hexdigest()
        if keep:
            os.makedirs(keep, exist_ok=True)
            with open(os.path.join(keep, f"{name}.csv"), "wb") as fh:
                fh.write(data)
    return {"case": name, "sha256": digest, "status": s["status"],
            "arrival_time_s": s.get("arrival_time_s"), "collisions": len(s.get("collisions", [])),
            "min_obstacle_clearance_m": s.get("min_obstacle_clearance_m"),
            "shape_error_final_m": s.get("shape_error_final_m")}


def moved(before: str, after: str) -> str:
    """How far the positions moved between two trajectories of one case (ticks both have)."""
    import numpy as np
    import pandas as pd
    if not os.path.exists(before):
        return "no earlier trajectory"
    a, b = pd.read_csv(before), pd.read_csv(after)
    n = min(len(a), len(b))
    d = np.hypot(a["x_m"][:n].to_numpy() - b["x_m"][:n].to_numpy(),
                 a["y_m"][:n].to_numpy() - b["y_m"][:n].to_numpy())
    cols = [c for c in a.columns if c in b.columns]
    same = (len(a) == len(b) and (a[cols].to_numpy() == b[cols].to_numpy()).all())
    same = "same values" if same else f"max {d.max():.2e} m"
    return f"{same}, ticks {a['tick'].max()} -> {b['tick'].max()}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m zswarm.benches.refhash", description=__doc__.splitlines()[0])
    ap.add_argument("--json", dest="json_path", help="also write the rows")
    from zswarm.scenarios import HERE as shipped
    ap.add_argument("--scenarios", default=shipped)
    ap.add_argument("--keep", metavar="DIR", help="keep each case's trajectory as DIR/<case>.csv")
    ap.add_argument("--against", metavar="DIR", help="a --keep folder of an earlier version: "
                    "how far each case's positions moved from it")
    args = ap.parse_args(argv)
    rows = []
    for name, file, sets in CASES:
        row = reference(name, file, sets, args.scenarios, keep=args.keep)
        if args.against and args.keep:
            row["moved"] = moved(os.path.join(args.against, f"{name}.csv"),
                                 os.path.join(args.keep, f"{name}.csv"))
        rows.append(row)
        arr = row["arrival_time_s"]
        clear = row["min_obstacle_clearance_m"]
        print(f"{name:24s} {row['sha256'][:16]}  {row['status']:8s} "
              f"arrival {'-' if arr is None else f'{arr:.2f} s':>8s}  "
              f"contacts {row['collisions']:3d}  clearance "
              f"{'-' if clear is None else f'{clear:.4f} m':>9s}"
              + (f"  {row['moved']}" if row.get("moved") else ""), flush=True)
    if args.json_path:
        with open(args.json_path, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
