"""``--set KEY=VALUE`` overrides on a raw scenario table: a dotted path (arrays indexed
from 0, ``obstacles.0.radius_m``) and a TOML value."""
from __future__ import annotations

import tomllib
from typing import Any

from zswarm.protocol.errors import ScenarioError


def parse_value(text: str) -> Any:
    """A TOML value (``1.5``, ``[20, 10]``, ``"x"``, ``true``); bare words are strings."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if text and all(c.isalnum() or c in "_-.:" for c in text):
            return text
        raise ScenarioError(f"--set: cannot read {text!r} as a TOML value") from None


def apply_override(raw: dict[str, Any], item: str) -> None:
    """Apply ``a.b.0.c=VALUE`` to a raw scenario table (arrays indexed from 0)."""
    path, eq, text = item.partition("=")
    if not eq or not path:
        raise ScenarioError(f"--set: expected KEY=VALUE, got {item!r}")
    parts = path.strip().split(".")
    node: Any = raw
    for depth, part in enumerate(parts[:-1]):
        here = ".".join(parts[:depth + 1])
        if isinstance(node, list):
            node = _index(node, part, here)
        elif isinstance(node, dict):
            if part not in node:
                node[part] = {}
            node = node[part]
        else:
            raise ScenarioError(f"--set {path}: {here} is not a table or array")
    last = parts[-1]
    value = parse_value(text.strip())
    if isinstance(node, list):
        i = _index_pos(node, last, path)
        node[i] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ScenarioError(f"--set {path}: parent is not a table or array")


def _index_pos(node: list[Any], part: str, here: str) -> int:
    if not part.isdigit():
        raise ScenarioError(f"--set: {here}: expected an array index from 0, got {part!r}")
    i = int(part)
    if i >= len(node):
        raise ScenarioError(f"--set: {here}: index {i} out of range (array has {len(node)})")
    return i


def _index(node: list[Any], part: str, here: str) -> Any:
    return node[_index_pos(node, part, here)]
