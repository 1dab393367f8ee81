"""The per-link book the world keeps from what each robot reports with its commands: pose
age at use, transport transit (realtime), the link-fault counters, and what each robot has
rejected. Pure bookkeeping: no I/O."""
from __future__ import annotations

from protocol.faults import percentile


class LinkBook:
    def __init__(self, realtime: bool) -> None:
        self.realtime = realtime
        self.ages: dict[str, list] = {}
        self.counts: dict[str, tuple] = {}
        self.transit: dict[str, list] = {}
        self.rejected_at_robots: dict[str, int] = {}

    def note(self, cmds: dict) -> None:
        """One tick's commands: each carries its robot's view of its incoming links."""
        for rid, c in cmds.items():
            for key, n in zip(c.rejected_keys, c.rejected_counts):
                self.rejected_at_robots[f"{key} (at robot {rid})"] = n
            for k, j in enumerate(c.link_from):
                try:
                    key = f"{j}->{rid}"
                    self.ages.setdefault(key, []).append(c.link_age_ms[k])
                    if self.realtime and k < len(c.link_transit_ms):
                        self.transit.setdefault(key, []).append(c.link_transit_ms[k])
                    self.counts[key] = (c.link_sent[k], c.link_delivered[k], c.link_dropped[k],
                                        c.link_duplicated[k], c.link_delay_ms_sum[k])
                except IndexError:      # ragged diagnostics: keep what is consistent
                    break

    def summary(self) -> dict:
        """``links`` of summary.json: {"j->i": {sent, delivered, dropped, ...}}."""
        out = {}
        for key in sorted(self.counts, key=lambda k: tuple(map(int, k.split("->")))):
            sent, delivered, dropped, dup, delay_sum = self.counts[key]
            ages = self.ages.get(key, [])
            out[key] = {"sent": sent, "delivered": delivered, "dropped": dropped, "duplicated": dup,
                        "drop_ratio": dropped / sent if sent else 0.0,
                        "delay_ms_mean": delay_sum / delivered if delivered else 0.0,
                        "age_ms_p50": percentile(ages, 50), "age_ms_p99": percentile(ages, 99)}
            if self.realtime:
                transit = self.transit.get(key, [])
                out[key]["transit_ms_p50"] = percentile(transit, 50)
                out[key]["transit_ms_p99"] = percentile(transit, 99)
        return out
