"""The contract between zswarm processes: keys, messages, codec, session config, scenario."""
import os as _os

from zswarm.protocol import compiled as _compiled

# the safety envelope (envelope) is compiled at install: its compiled module only while it
# is its source's own (zswarm.protocol.compiled)
_compiled.prefer_current(__name__, _os.path.dirname(_os.path.abspath(__file__)))
