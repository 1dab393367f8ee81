"""Zenoh session configuration for zswarm processes.

Topology (STACK-NOTES): with multicast and gossip scouting off, peers do not forward for
one another, so one process is the hub (``router`` mode, listening) and every other
process is a ``client`` that connects to it. The world is the hub; robots and the
launcher are clients. Endpoints are explicit (``tcp/127.0.0.1:PORT`` on one host).

Keys we set and why:
- ``mode``: "router" for the hub, "client" for everyone else (see above).
- ``listen/endpoints`` / ``connect/endpoints``: explicit, never discovered.
- ``scouting/multicast/enabled`` = false, ``scouting/gossip/enabled`` = false: discovery
  is slow or broken on many networks; never depend on it.
- ``connect/timeout_ms`` = -1, ``connect/exit_on_failure`` = false, ``connect/retry``
  (20 ms first, 200 ms at most): a client may start before its hub; ``zenoh.open`` then
  waits for it instead of failing.
- ``transport/link/tx/lease`` (robots only, when given): a short lease so that a hung
  process is seen as gone quickly.
"""
from __future__ import annotations

import json
import socket

import zenoh


def free_tcp_endpoint(host: str = "127.0.0.1") -> str:
    """A ``tcp/host:port`` endpoint on a port that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        port = sock.getsockname()[1]
    return f"tcp/{host}:{port}"


def _base() -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    return conf


def hub_config(listen: list[str]) -> zenoh.Config:
    """The world's session: a router listening on explicit endpoints."""
    conf = _base()
    conf.insert_json5("mode", json.dumps("router"))
    conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    return conf


def client_config(connect: list[str], *, lease_ms: int | None = None) -> zenoh.Config:
    """A robot's or the launcher's session: a client of the hub, waiting for it if needed."""
    conf = _base()
    conf.insert_json5("mode", json.dumps("client"))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    conf.insert_json5("connect/timeout_ms", "-1")
    conf.insert_json5("connect/exit_on_failure", "false")
    conf.insert_json5("connect/retry", '{"period_init_ms": 20, "period_max_ms": 200}')
    if lease_ms is not None:
        conf.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
    return conf
