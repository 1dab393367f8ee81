"""The scenarios that ship with zswarm (package data: ``zswarm.scenarios.path(name)``)."""
from __future__ import annotations

import os

HERE = os.path.dirname(os.path.abspath(__file__))


def path(name: str) -> str:
    """The file of a shipped scenario, e.g. ``path("paper_potential.toml")``."""
    return os.path.join(HERE, name)
