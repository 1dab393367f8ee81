"""The robot's compiled modules (zswarm.protocol.compiled, group ``zswarm.agents``): which
they are, whether each is in use, and the guard ``zswarm.agents`` runs before any of them
is imported."""
from __future__ import annotations

from zswarm.protocol import compiled as _group

PACKAGE = "zswarm.agents"
HOT = _group.GROUPS[PACKAGE][1]


def compiled(module: str) -> bool:
    """Whether ``zswarm.agents.<module>`` was imported from its compiled extension."""
    return _group.compiled(PACKAGE, module)


def prefer_current(package_dir: str) -> None:
    _group.prefer_current(PACKAGE, package_dir)
