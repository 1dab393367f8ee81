"""The error a scenario that cannot run raises, apart from the modules that raise it (the
schema's checks, overrides, the safety checks), so none of them imports another for it.
``zswarm.protocol.scenario.ScenarioError`` is this class."""
from __future__ import annotations


class ScenarioError(ValueError):
    """A scenario that cannot be run; the message names the key."""
