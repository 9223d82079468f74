"""Free loopback ports (racy by nature: the port is free now; fine for tests and
for `swarmctl run --ports auto`, which binds at once)."""
from __future__ import annotations

import socket


def free_port(kind: int = socket.SOCK_STREAM, host: str = "127.0.0.1") -> int:
    """A port on ``host`` that is free right now for ``kind`` (SOCK_STREAM / SOCK_DGRAM)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def free_tcp_port(host: str = "127.0.0.1") -> int:
    return free_port(socket.SOCK_STREAM, host)


def free_udp_port(host: str = "127.0.0.1") -> int:
    return free_port(socket.SOCK_DGRAM, host)


def free_udp_block(n: int, host: str = "127.0.0.1", tries: int = 50) -> int:
    """The first of ``n`` consecutive UDP ports on ``host`` that are free right now (a
    bridge numbers its vehicles' ports from a base). Drawn below Linux's ephemeral range
    (32768-60999), so a later bind to port 0 is never handed one of them."""
    import random
    for _ in range(tries):
        base = random.randint(20000, 32767 - n)
        socks = []
        try:
            for k in range(n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind((host, base + k))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError(f"no block of {n} free UDP ports on {host}")
