"""Checks the fleet commands run before they fly: a law that cannot fly a real vehicle
(domain/flight_law.py), Zenoh endpoints that do not answer."""
from __future__ import annotations

import asyncio

from .errors import UsageError


def law_warnings(path: str, cfg) -> tuple[str, ...]:
    """The lines `swarmctl run` warns with when the config's law cannot fly a vehicle
    safely (domain/flight_law.py): one per reason, then what to fly instead."""
    from ..domain.flight_law import FLIGHT_CONFIG, flight_law_problems
    why = flight_law_problems(cfg, simulated=True)
    if not why:
        return ()
    return (*(f"swarmctl run: warning: {path}: {w}" for w in why),
            f"swarmctl run: warning: {path} is flown anyway (simulated vehicles, floor and "
            f"ceiling kept; --check fails the run on a broken invariant): for a flight, use a "
            f"config of the flight form such as {FLIGHT_CONFIG}")


def refuse_unflyable(path: str, cfg, command: str) -> None:
    """`swarmctl agent` / `fleet` fly real autopilots: a law that cannot is refused in one
    line (domain/flight_law.py)."""
    from ..domain.flight_law import FLIGHT_CONFIG, flight_law_problems
    why = flight_law_problems(cfg, simulated=False)
    if why:
        raise UsageError(f"{command}: {path}: refused, its law cannot fly a vehicle safely: "
                         f"{'; '.join(why)}: use a config with the safety layer "
                         f"(controller.safety.mode: cbf), such as {FLIGHT_CONFIG}")


# transports that run over TCP (checked by opening a connection)
_TCP_TRANSPORTS = ("tcp", "tls", "ws")


async def unreachable_endpoints(endpoints, timeout_s: float = 3.0) -> dict:
    """Preflight of the Zenoh endpoints the agent connects to: {endpoint: why} for
    each TCP-based one that refuses or does not answer (Zenoh itself retries in
    the background without a word). UDP/QUIC/serial ones cannot be checked so."""
    async def probe(ep):
        proto, _, addr = ep.partition("/")
        if proto not in _TCP_TRANSPORTS:
            return None
        host, _, port = addr.split("?")[0].split("#")[0].rpartition(":")
        try:
            async with asyncio.timeout(timeout_s):
                _, w = await asyncio.open_connection(host.strip("[]"), int(port))
            w.close()
            return None
        except ConnectionRefusedError:
            return "connection refused"
        except (TimeoutError, asyncio.TimeoutError):
            return f"no answer in {timeout_s:g} s"
        except OSError as exc:
            return exc.strerror or str(exc)
    whys = await asyncio.gather(*(probe(ep) for ep in endpoints))
    return {ep: why for ep, why in zip(endpoints, whys) if why is not None}
