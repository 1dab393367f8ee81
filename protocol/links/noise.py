"""Noise: Gaussian noise on a received pose, ``noise_position_m`` on x and y and
``noise_heading_rad`` on the heading (Box-Muller on the link's seeded draws)."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

from zswarm.protocol.links.draws import STREAM_NOISE, uniform
from zswarm.protocol.schema import F, non_negative

if TYPE_CHECKING:
    from zswarm.protocol.links.faults import Link

KEYS = (("noise_position_m", F("float", 0.0, non_negative)),
        ("noise_heading_rad", F("float", 0.0, non_negative)))
MEANINGS = {
    "noise_position_m": "standard deviation of Gaussian noise on a received pose's x and y",
    "noise_heading_rad": "standard deviation of Gaussian noise on a received pose's heading",
}


def active(link: Link) -> bool:
    return bool(link.params.noise_position_m or link.params.noise_heading_rad)


def noise(link: Link, seq: int) -> tuple[float, float, float]:
    """(dx, dy, dtheta) for the pose of tick seq."""
    sp, sh = link.params.noise_position_m, link.params.noise_heading_rad
    out = []
    for k in range(2):
        u1 = max(uniform(link.seed, link.src, link.dst, seq, STREAM_NOISE + 8 * k), 1e-300)
        u2 = uniform(link.seed, link.src, link.dst, seq, STREAM_NOISE + 8 * k + 4)
        rad = math.sqrt(-2.0 * math.log(u1))
        out += [rad * math.cos(2 * math.pi * u2), rad * math.sin(2 * math.pi * u2)]
    return sp * out[0], sp * out[1], sh * out[2]
