"""OpeningClient against a real router on loopback: a refusal is told by the router's
answer (not by waiting out a silence), a hub that starts after its client is waited for,
and a port that takes TCP but never answers is refused after the silence."""
import socket
import threading
import time

import pytest
import zenoh

from zswarm.protocol import security
from zswarm.protocol.session import OpeningClient, Refused, client_config, free_tcp_endpoint, hub_config


def closed_router(endpoint):
    """A router with a closed run's authentication; (session, bundle, password file)."""
    bundle = security.make_bundle("opening", [1])
    conf = hub_config([endpoint])
    path = security.secure_hub(conf, bundle, [1])
    return zenoh.open(conf), bundle, path


def test_a_client_without_credentials_is_refused_by_the_routers_answer():
    endpoint = free_tcp_endpoint()
    router, bundle, path = closed_router(endpoint)
    told = []
    try:
        with router:
            opening = OpeningClient(client_config([endpoint]), [endpoint], on_refused=told.append)
            with pytest.raises(Refused) as exc:
                opening.wait(stopped=lambda: False)
            # the router's answer, not the silence rule ("opened no session for 8 s")
            assert "refused this session" in str(exc.value)
            assert told == [str(exc.value)]
            # the same router takes robot 1 with its credentials
            conf = client_config([endpoint])
            security.secure_client(conf, bundle, security.robot_user(1))
            session = OpeningClient(conf, [endpoint]).wait(stopped=lambda: False)
            assert session is not None
            session.close()
    finally:
        security.forget(path)


def test_a_client_started_before_its_hub_waits_for_it():
    endpoint = free_tcp_endpoint()
    opening = OpeningClient(client_config([endpoint]), [endpoint])
    time.sleep(0.8)                       # several attempts find nothing listening
    assert opening.thread.is_alive()
    with zenoh.open(hub_config([endpoint])):
        session = opening.wait(stopped=lambda: False)
        assert session is not None
        session.close()


def test_a_port_that_takes_tcp_and_never_answers_is_refused_after_the_silence():
    listener = socket.create_server(("127.0.0.1", 0))
    port = listener.getsockname()[1]
    held = []

    def accept():                         # take connections, say nothing, close nothing
        listener.settimeout(0.2)
        while not stop.is_set():
            try:
                held.append(listener.accept()[0])
            except OSError:
                continue
    stop = threading.Event()
    acceptor = threading.Thread(target=accept, daemon=True)
    acceptor.start()
    endpoint = f"tcp/127.0.0.1:{port}"
    try:
        opening = OpeningClient(client_config([endpoint]), [endpoint])
        with pytest.raises(Refused, match="opened no session for 1.5 s"):
            opening.wait(stopped=lambda: False, silent_after_s=1.5)
    finally:
        stop.set()
        acceptor.join()
        for conn in held:
            conn.close()
        listener.close()


def test_a_stopped_wait_returns_none():
    endpoint = free_tcp_endpoint()
    opening = OpeningClient(client_config([endpoint]), [endpoint])
    assert opening.wait(stopped=lambda: True) is None
    assert opening.given_up.is_set()
