"""Zenoh session configuration for zswarm processes.

Topology (docs/design.md, section 11): with multicast and gossip scouting off, peers do not forward for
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
  waits for it instead of failing. Our own processes open through ``OpeningClient``
  instead, which makes single attempts with the same back-off, to tell a refusal from a
  hub not up yet.
- ``transport/link/tx/lease`` (when given): on a robot, a short lease so that a hung robot
  is seen as gone quickly; on the world, a long one, so that robots keep a stopped world
  (zswarm.world.pauses).
- ``transport/shared_memory/enabled`` = false: with it on (Zenoh's default), every process
  that once puts a message above 3 KB (a robot's report) makes a 16 MB shared-memory pool
  that the router maps: the world held 530 MB of shared pages in a 30-robot run. Our
  messages are small; TCP on loopback carries them.

And one setting that is not a key: Zenoh's thread layout (``ZENOH_RUNTIME``, read when the
first session of a process opens). Zenoh runs its tasks on five tokio runtimes, each with
its own threads (app 1, acc 1, rx 2, tx 1, net 1). A swarm runs a dozen such processes on a
few cores, and each message wakes a receiving thread that hands it on to another. A client
(a robot, the launcher) runs its receiving, accepting and network tasks on the application
runtime's one thread (``CLIENT_RUNTIME``, Zenoh's ``handover``) and keeps the transmitting
runtime apart (a put that waits for room in a full queue never waits on the thread that
would drain it). The hub keeps Zenoh's layout: it routes every robot's messages, and
with one receiving thread a 30-robot 50 Hz run fell further behind. A layout the user set
is kept. Paired runs in docs/performance.md.
"""
from __future__ import annotations

import json
import os
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

from zswarm.protocol.messages import MAX_REPORT_BYTES

MAX_WIRE_BYTES = MAX_REPORT_BYTES + 4096      # a report, its key and Zenoh's headers


CLIENT_RUNTIME = "(rx: (handover: app), acc: (handover: app), net: (handover: app))"


def use_runtime_layout(role: str) -> None:
    """Zenoh's threads laid out for ``role`` (see above), unless the user set a layout: a
    client's is ``CLIENT_RUNTIME``; the hub's is Zenoh's own, also when it inherited the
    client's from the process that started it (the launcher is a client)."""
    current = os.environ.get("ZENOH_RUNTIME")
    if current is not None and current != CLIENT_RUNTIME:
        return
    if role == "hub":
        os.environ.pop("ZENOH_RUNTIME", None)
    else:
        os.environ["ZENOH_RUNTIME"] = CLIENT_RUNTIME


class SessionConfigError(ValueError):
    """A Zenoh configuration that cannot carry a swarm's traffic."""


_DEFAULTS = zenoh.Config()


def _unset(conf: zenoh.Config, key: str) -> bool:
    """True where the user's file left the key at Zenoh's default."""
    value = conf.get_json(key)
    return value in ("null", "[]", "{}", '""') or value == _DEFAULTS.get_json(key)


def _setdefault(conf: zenoh.Config, key: str, json5: str) -> None:
    if _unset(conf, key):
        conf.insert_json5(key, json5)


def merged_config(path: str | None, role: str, endpoints: list[str], *,
                  lease_ms: int | None = None) -> zenoh.Config:
    """A user's standard Zenoh JSON5 file (``--zenoh-config``) with our settings applied
    only where it sets nothing, then checked. role: "hub" (the world) or "client"."""
    use_runtime_layout(role)
    if path:
        try:
            conf = zenoh.Config.from_file(path)
        except Exception as exc:
            raise SessionConfigError(f"--zenoh-config {path}: {str(exc).splitlines()[0]}") from None
    else:
        conf = zenoh.Config()
    _setdefault(conf, "scouting/multicast/enabled", "false")
    _setdefault(conf, "scouting/gossip/enabled", "false")
    _setdefault(conf, "transport/shared_memory/enabled", "false")
    # the largest message any of our sessions takes is a report: a bigger one is dropped by
    # Zenoh itself, before Python copies its payload (Zenoh's own default is 1 GiB)
    _setdefault(conf, "transport/link/rx/max_message_size", str(MAX_WIRE_BYTES))
    if role == "hub":
        _setdefault(conf, "mode", json.dumps("router"))
        if endpoints:
            _setdefault(conf, "listen/endpoints", json.dumps(list(endpoints)))
    else:
        _setdefault(conf, "mode", json.dumps("client"))
        if endpoints:
            _setdefault(conf, "connect/endpoints", json.dumps(list(endpoints)))
        _setdefault(conf, "connect/timeout_ms", "-1")
        _setdefault(conf, "connect/exit_on_failure", "false")
        _setdefault(conf, "connect/retry", '{"period_init_ms": 20, "period_max_ms": 200}')
    if lease_ms is not None:
        _setdefault(conf, "transport/link/tx/lease", str(int(lease_ms)))
    check_config(conf, role)
    return conf


def check_config(conf: zenoh.Config, role: str) -> None:
    """Refuse, in one line, a configuration that cannot carry robot-to-robot traffic."""
    mode = json.loads(conf.get_json("mode"))
    gossip = json.loads(conf.get_json("scouting/gossip/enabled"))
    multicast = json.loads(conf.get_json("scouting/multicast/enabled"))
    listen = json.loads(conf.get_json("listen/endpoints"))
    connect = json.loads(conf.get_json("connect/endpoints"))
    if isinstance(listen, dict):
        listen = [e for v in listen.values() for e in (v or [])]
    if isinstance(connect, dict):
        connect = [e for v in connect.values() for e in (v or [])]
    if role == "hub":
        if mode not in ("router", "peer"):
            raise SessionConfigError(f"zenoh config: the world is the swarm's hub and must be a "
                                     f"router (or a listening peer), not {mode!r}")
        if not listen:
            raise SessionConfigError("zenoh config: the world must listen on an endpoint (--listen)")
        return
    if mode == "peer" and gossip is False and multicast is False:
        raise SessionConfigError("zenoh config: peers with gossip and multicast scouting off do not "
                                 "forward for one another, so robot-to-robot poses would not flow; "
                                 "use mode \"client\" of the world's router, or enable gossip")
    if mode == "client" and not connect:
        raise SessionConfigError("zenoh config: a client needs connect endpoints (--connect)")


LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "[::1]", "::1")


def beyond_loopback(endpoints: list[str]) -> list[str]:
    """The endpoints that listen on more than this host's loopback (``tcp/0.0.0.0:7447``,
    ``tcp/192.168.1.5:7447``, ...)."""
    out = []
    for ep in endpoints:
        where = ep.split("/", 1)[-1].split("#", 1)[0]
        host = where.rsplit(":", 1)[0] if ":" in where else where
        if host not in LOOPBACK_HOSTS and not host.startswith("127."):
            out.append(ep)
    return out


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port on ``host`` that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def free_tcp_endpoint(host: str = "127.0.0.1") -> str:
    """A ``tcp/host:port`` endpoint on a port that was free a moment ago."""
    return f"tcp/{host}:{free_port(host)}"


def hub_config(listen: list[str], path: str | None = None, *,
               lease_ms: int | None = None) -> zenoh.Config:
    """The world's session: a router listening on explicit endpoints."""
    return merged_config(path, "hub", listen, lease_ms=lease_ms)


def client_config(connect: list[str], *, lease_ms: int | None = None,
                  path: str | None = None) -> zenoh.Config:
    """A robot's or the launcher's session: a client of the hub, waiting for it if needed."""
    return merged_config(path, "client", connect, lease_ms=lease_ms)


class Refused(RuntimeError):
    """The world's router accepts connections but opens no session for this client."""


def _probe(endpoint: str, timeout_s: float) -> str:
    """A TCP connection to a tcp/ or tls/ endpoint's address: "taken", "refused" (nothing
    listens there), or "no answer" (a timeout, another error, or no stream endpoint)."""
    proto, _, rest = endpoint.partition("/")
    if proto not in ("tcp", "tls"):
        return "no answer"
    host, _, port = rest.split("#", 1)[0].rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s):
            return "taken"
    except ConnectionRefusedError:
        return "refused"
    except (OSError, ValueError):
        return "no answer"


def _reachable(endpoint: str, timeout_s: float = 0.5) -> bool:
    """Whether something accepts TCP connections at a tcp/ or tls/ endpoint's address."""
    return _probe(endpoint, timeout_s) == "taken"


def refuses(endpoint: str, timeout_s: float = 0.5) -> bool:
    """Whether nothing listens at a tcp/ or tls/ endpoint's address any more: the host
    answered the connection with a refusal. A connection taken, or one that only times out
    (a stopped process's full backlog, a host that does not answer), is not a refusal."""
    return _probe(endpoint, timeout_s) == "refused"


# A refused client is told so by its first attempt: the router closes the handshake (no
# or wrong credentials, another run's, a session id taken, a certificate not the swarm's),
# so one attempt fails while the endpoint accepts TCP. Such failures over half a second,
# three at least, say it (one may have raced a router that was still starting, or met a
# router holding its most pending handshakes, 100, at a 100-robot start). A healthy open takes
# milliseconds (101 processes of a 100-robot run open theirs within 4 s in all, started
# together on 2 cores); an endpoint that accepts TCP for this long and completes no
# handshake at all (not a Zenoh router, or one that hangs) refuses this client too
REFUSED_ATTEMPTS = 3
REFUSED_OVER_S = 0.5
SILENT_AFTER_S = 8.0
RETRY_S = (0.02, 0.2)          # the back-off between attempts, first and at most


def one_attempt(conf: zenoh.Config) -> zenoh.Config:
    """``conf`` for a single connection attempt: ``zenoh.open`` fails at once when no
    endpoint takes the session, instead of retrying for ever (a user's connect timeout is
    then this loop's: it retries until the caller stops it)."""
    attempt = zenoh.Config.from_json5(str(conf))
    attempt.insert_json5("connect/timeout_ms", "0")
    attempt.insert_json5("connect/exit_on_failure", "true")
    return attempt


class OpeningClient:
    """A client session being opened on a helper thread from the moment this is made, so
    that the caller can go on with its own start-up meanwhile, then ``wait`` for it while
    answering signals. The thread makes single attempts with back-off (the hub may start
    after its clients) and tells a refusal from a hub not up yet: an attempt that fails
    while an endpoint accepts TCP was refused by the router."""

    def __init__(self, conf: zenoh.Config, endpoints: list[str], *,
                 on_refused: Callable[[str], None] | None = None) -> None:
        """``on_refused``, if given, is called on the helper thread with the reason as soon
        as the router has refused the session, whatever the caller is doing then (a robot
        says it and exits: its start-up need not finish first); should it return, ``wait``
        raises Refused as it does without one."""
        self.endpoints = endpoints
        self.box: dict[str, Any] = {}
        self.started = time.monotonic()
        self.given_up = threading.Event()
        attempt = one_attempt(conf)

        def opener() -> None:
            refusals, since, pause_s = 0, 0.0, RETRY_S[0]
            while not self.given_up.is_set():
                try:
                    self.box["session"] = zenoh.open(attempt)
                    return
                except zenoh.ZError:
                    pass
                except Exception as exc:          # told to the main thread
                    self.box["error"] = exc
                    return
                if any(_reachable(e, 0.2) for e in endpoints):
                    refusals, since = refusals + 1, since if refusals else time.monotonic()
                else:
                    refusals = 0
                if refusals >= REFUSED_ATTEMPTS and time.monotonic() - since >= REFUSED_OVER_S:
                    self.box["refused"] = (f"the world at {' '.join(endpoints)} accepts connections "
                                           "but refused this session")
                    if on_refused is not None:
                        on_refused(self.box["refused"])
                    return
                self.given_up.wait(pause_s)
                pause_s = min(2 * pause_s, RETRY_S[1])
        self.thread = threading.Thread(target=opener, name="zenoh-open", daemon=True)
        self.thread.start()

    def wait(self, *, stopped: Callable[[], bool], silent_after_s: float = SILENT_AFTER_S,
             poll_s: float = 0.05) -> zenoh.Session | None:
        """The session, or None once ``stopped()`` is true first (the helper thread may
        then be inside an attempt: the caller leaves with ``os._exit``, having nothing to
        clean up); ``stopped`` may also raise, to give up with its own error. Raises Refused
        when the router refused the session (credentials, TLS certificates, another run, a
        session id taken), or when an endpoint has accepted TCP connections for
        ``silent_after_s`` and no session opened."""
        reachable_since = None
        next_probe = self.started + 1.0
        try:
            while self.thread.is_alive():
                self.thread.join(poll_s)
                if stopped():
                    return None
                now = time.monotonic()
                if not self.thread.is_alive() or now < next_probe:
                    continue
                next_probe = now + 0.5
                if any(_reachable(e, 0.2) for e in self.endpoints):
                    reachable_since = reachable_since or now
                    if now - reachable_since >= silent_after_s:
                        raise Refused(f"the world at {' '.join(self.endpoints)} accepts connections "
                                      f"but opened no session for {silent_after_s:g} s")
                else:
                    reachable_since = None
        finally:
            self.given_up.set()
        if "refused" in self.box:
            raise Refused(self.box["refused"])
        if "error" in self.box:
            raise self.box["error"]
        session: zenoh.Session = self.box["session"]
        return session


def open_client(conf: zenoh.Config, endpoints: list[str], *, stopped: Callable[[], bool],
                poll_s: float = 0.05) -> zenoh.Session | None:
    """Open a client session while answering signals (``OpeningClient.wait``)."""
    return OpeningClient(conf, endpoints).wait(stopped=stopped, poll_s=poll_s)
