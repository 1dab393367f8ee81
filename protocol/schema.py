"""The parts a scenario schema is written in: a field's kind, default and check. Here so
that a module that declares its own keys (a link model, zswarm.protocol.links.models) writes
them as zswarm.protocol.scenario does, without importing it."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class F:
    """One field of the schema: kind, default (``REQUIRED`` when none), extra check."""
    kind: str
    default: Any = None
    check: Callable[[Any], str | None] | None = None
    sub: dict[str, Any] | None = None
    choices: tuple[Any, ...] = ()


REQUIRED = object()


def positive(x: float) -> str | None:
    return None if x > 0 else "a value > 0"


def non_negative(x: float) -> str | None:
    return None if x >= 0 else "a value >= 0"


def non_positive(x: float) -> str | None:
    return None if x <= 0 else "a value <= 0"


def unit_interval(x: float) -> str | None:
    return None if 0 <= x <= 1 else "a value in [0, 1]"


def share(x: float) -> str | None:
    return None if 0 < x <= 1 else "a value in (0, 1]"
