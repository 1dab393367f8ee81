"""The records of the world's intake: what its Zenoh callbacks queue for the main thread
besides the robots' Command and Report records (one dispatch on the record's type,
``WorldShell.handle``), and what it keeps of a robot it lost. Pure data."""
from __future__ import annotations

import enum
from dataclasses import dataclass


# what the callbacks queue for the main thread besides Command and Report records
@dataclass(frozen=True, slots=True, kw_only=True)
class Bad:
    """A message that failed its checks, on ``key``."""
    key: str
    why: str


@dataclass(frozen=True, slots=True, kw_only=True)
class Alive:
    """A robot's liveliness token came (up) or went."""
    robot_id: int
    up: bool


class LostCause(enum.Enum):
    TOKEN_GONE = "token-gone"            # its process or its link died
    SILENT = "silent"                    # no command for the liveness timeout


@dataclass(frozen=True, slots=True, kw_only=True)
class Lost:
    """A robot the world gave up on: when, why (typed), and what its key carried."""
    robot: int
    t_s: float
    tick: int
    cause: LostCause
    why: str
    other_fingerprint: str | None = None   # a command on its key carried this scenario's
    detected_unix_s: float = 0.0

    @property
    def reason(self) -> str:
        if self.other_fingerprint is None:
            return self.why
        return (f"{self.why} (a command on its key carried another scenario's fingerprint, "
                f"{self.other_fingerprint})")

    def as_dict(self) -> dict:
        return {"robot": self.robot, "t_s": self.t_s, "tick": self.tick, "reason": self.reason,
                "cause": self.cause.value, "detected_unix_s": self.detected_unix_s}
