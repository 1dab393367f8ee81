"""One robot: pure control maths and the thin process shell that wires it to Zenoh."""
import os as _os

from zswarm.agents._compiled import prefer_current as _prefer_current

_prefer_current(_os.path.dirname(_os.path.abspath(__file__)))
