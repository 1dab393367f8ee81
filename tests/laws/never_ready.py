"""A user law whose import never finishes: a robot process that never comes up."""
import time

time.sleep(3600)


def law(obs, setup, memory):  # pragma: no cover - never reached
    raise RuntimeError("unreachable")
