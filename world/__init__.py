"""The world: physics, obstacles, collision and arrival checks, the clock, recording."""
import os as _os

from zswarm.protocol import compiled as _compiled

# the physics step and the checks are compiled at install: their compiled modules only
# while they are their sources' own (zswarm.protocol.compiled)
_compiled.prefer_current(__name__, _os.path.dirname(_os.path.abspath(__file__)))
