"""links.png: the delivered share of the poses against the distance between the robots,
from links.csv (each watched link: delivered over sent at its mean distance) and, with a
channel (``network.model``), summary.json's ``network`` bins (every pair of robots, 5 m
bins). Configured beside achieved: the title names the model and the configured loss."""
from __future__ import annotations

import csv
import json
import os
from typing import Any


def links_figure(plt: Any, run_dir: str, sc: dict, save: Any) -> bool:
    """Draw links.png when the run has a links.csv with links in it; False if not."""
    path = os.path.join(run_dir, "links.csv")
    if not os.path.exists(path):
        return False
    with open(path, newline="", encoding="utf-8") as fh:
        rows = [r for r in csv.DictReader(fh) if r["distance_m_mean"] and int(r["sent"])]
    if not rows:
        return False
    with open(os.path.join(run_dir, "summary.json"), encoding="utf-8") as fh:
        net = json.load(fh).get("network", {})
    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    ax.plot([float(r["distance_m_mean"]) for r in rows],
            [int(r["delivered"]) / int(r["sent"]) for r in rows], "o", ms=3, alpha=0.6, color="tab:blue",
            label="each watched link (delivered / sent at its mean distance)")
    bins = net.get("delivered_share_by_distance") or []
    if bins:
        ax.step([b["from_m"] for b in bins] + [bins[-1]["to_m"]],
                [b["delivered_share"] for b in bins] + [bins[-1]["delivered_share"]], where="post",
                color="k", lw=1.5, label="the channel, every pair (5 m bins)")
    model = sc["network"]["model"]
    ax.set_title(f"network.model = {model!r}; configured loss {sc['network']['loss']:g}, "
                 f"delay {sc['network']['delay_ms']:g} ms")
    ax.set_xlabel("distance between the robots (m)")
    ax.set_ylabel("delivered share of the poses")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    save(fig, "links.png")
    return True
