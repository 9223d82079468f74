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


# --- the ecosystems' port layout, keyed on the swarm id ------------------------------------
#: PX4 SITL instance i (0-based) sends its offboard MAVLink to UDP 14540+i from 14580+i;
#: ArduPilot SITL instance i serves MAVLink on TCP 5760+10i.
PX4_UDP_BASE, PX4_UDP_LOCAL_BASE, ARDUPILOT_TCP_BASE, TCP_STRIDE = 14540, 14580, 5760, 10
MAX_PORT = 65535


def vehicle_udp_port(vehicle_id: int, base: int = PX4_UDP_BASE) -> int:
    """The UDP port vehicle ``vehicle_id``'s telemetry goes to (its agent's ``udpin`` port):
    ``base + id - 1``. Keyed on the swarm id, not the MAVLink sysid, so it is the same
    whichever bridge process serves the vehicle and never repeats within a swarm."""
    return base + vehicle_id - 1


def vehicle_udp_local_port(vehicle_id: int, base: int = PX4_UDP_LOCAL_BASE) -> int:
    """The UDP port the vehicle sends from (``base + id - 1``; base 0: a free port)."""
    return base and base + vehicle_id - 1


def vehicle_tcp_port(vehicle_id: int, base: int = ARDUPILOT_TCP_BASE) -> int:
    """The vehicle's MAVLink TCP server (``base + 10 (id - 1)``; base 0: a free port)."""
    return base and base + TCP_STRIDE * (vehicle_id - 1)


def layout_problem(served_ids, all_ids, udp_base: int, udp_local_base: int, tcp_base: int,
                   udp: bool = True, tcp: bool = True) -> str | None:
    """One line naming the flag whose layout does not fit, or None.

    ``served_ids``: the vehicles of this bridge process; ``all_ids``: every vehicle of
    the swarm (their ``udpin`` ports are taken by their agents, whichever bridge serves
    them). A port must be <= 65535, and no vehicle may send from a port that is some
    vehicle's ``udpin`` port (its telemetry would go to the wrong vehicle's socket)."""
    top = max(served_ids)
    checks = [("--udp-base", udp_base, vehicle_udp_port(top, udp_base), udp),
              ("--udp-local-base", udp_local_base, vehicle_udp_local_port(top, udp_local_base), udp),
              ("--tcp-base", tcp_base, vehicle_tcp_port(top, tcp_base), tcp)]
    for flag, base, port, used in checks:
        if used and base and port > MAX_PORT:
            return (f"argument {flag}: {base} + {port - base} for vehicle {top} is above "
                    f"{MAX_PORT}; use a base of at most {MAX_PORT - (port - base)}")
    return udp_clash(served_ids, all_ids, udp_base, udp_local_base) if udp else None


def udp_clash(served_ids, all_ids, udp_base: int, udp_local_base: int) -> str | None:
    """One line if a served vehicle would send from some vehicle's UDP (``udpin``) port."""
    if udp_local_base:
        remote = {vehicle_udp_port(i, udp_base): i for i in all_ids}
        for i in sorted(served_ids):
            other = remote.get(vehicle_udp_local_port(i, udp_local_base))
            if other is not None:
                lo = vehicle_udp_port(min(all_ids), udp_base)
                hi = vehicle_udp_port(max(all_ids), udp_base)
                return (f"argument --udp-local-base: vehicle {i} would send from "
                        f"{vehicle_udp_local_port(i, udp_local_base)}, vehicle {other}'s UDP port "
                        f"(--udp-base {udp_base} + {other - 1}); use --udp-local-base 0 (free "
                        f"ports) or a base whose ports miss the vehicles' UDP ports {lo}..{hi}")
    return None
