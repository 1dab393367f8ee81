"""The far end of the benchmark's round trips: a Zenoh client (the robots' session
settings) or a UDP socket that sends every message straight back."""
from __future__ import annotations

import socket
import sys

import zenoh

from zswarm.protocol.session import client_config


def zenoh_pong(endpoint: str, ping_key: str, pong_key: str, count: int) -> None:
    with zenoh.open(client_config([endpoint])) as session:
        pub = session.declare_publisher(pong_key, congestion_control=zenoh.CongestionControl.BLOCK)
        sub = session.declare_subscriber(ping_key, zenoh.handlers.FifoChannel(1024))
        token = session.liveliness().declare_token(pong_key + "/ready")
        for _ in range(count):
            sample = sub.recv()
            pub.put(sample.payload)
        token.undeclare()
        sub.undeclare()


def udp_pong(port: int, count: int) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", port))
        for _ in range(count):
            data, addr = sock.recvfrom(2048)
            sock.sendto(data, addr)


if __name__ == "__main__":
    if sys.argv[1] == "zenoh":
        zenoh_pong(sys.argv[2], sys.argv[3], sys.argv[4], int(sys.argv[5]))
    else:
        udp_pong(int(sys.argv[2]), int(sys.argv[3]))
