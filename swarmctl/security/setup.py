"""Which keys a command uses: ``--keys DIR`` (and ``--identity``) or the config's
``bus.security``; and the one warning of a bus opened beyond loopback without them.

Every refusal is a ``keys.KeyError_`` whose message names the option or config
field and the file; the CLI turns it into one ``swarmctl: error:`` line.
"""
from __future__ import annotations

import ipaddress
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from . import keys as K
from .bus import SecuritySpec, from_dir, from_files, pick_identity
from .signing import CommandSigner, CommandVerifier


@dataclass(frozen=True)
class Secured:
    """What one session of a secured swarm needs."""

    spec: SecuritySpec
    signer: CommandSigner        # signs this identity's commands (operators)
    verifier: CommandVerifier    # checks received commands (agents)

    @property
    def identity(self) -> str:
        return self.spec.identity


def resolve(keys_dir: str | None, identity: str | None, roles: tuple[str, ...], *,
            bus_security=None, config_path: str | None = None,
            swarm: str | None = None) -> Secured | None:
    """The keys of a command, or None when the swarm is not secured.

    ``roles``: the roles this command may act as, in order of preference
    (``("vehicle",)`` with ``identity="vehicle-3"`` for an agent; ``("operator",)``
    for commands; ``("observer", "operator")`` for read-only tools).
    ``bus_security``: the config's ``bus.security`` (``BusSecurityCfg``) if any.
    """
    if keys_dir is not None:
        ident = pick_identity(keys_dir, roles, identity)
        spec = from_dir(keys_dir, ident)
        roster = Path(keys_dir) / K.ROSTER
        what = f"--keys {keys_dir}"
    elif bus_security is not None:
        base = Path(config_path).parent if config_path else Path(".")
        field = f"{config_path or '<config>'}: bus.security"

        def at(p):
            return None if p is None else (Path(p) if Path(p).is_absolute() else base / p)
        if bus_security.keys is not None:
            d = at(bus_security.keys)
            if not d.is_dir():
                raise K.KeyError_(f"{field}.keys: no such directory {d}")
            ident = pick_identity(d, roles, identity)
            spec = from_files(d / "ca.pem", d / f"{ident}.pem", d / f"{ident}.key", d / K.ROSTER,
                              what=field)
            roster = d / K.ROSTER
        else:
            spec = from_files(at(bus_security.ca), at(bus_security.cert), at(bus_security.key),
                              at(bus_security.roster), what=field)
            roster = at(bus_security.roster) or at(bus_security.ca).parent / K.ROSTER
        what = field
    else:
        return None
    role = spec.identity.split("-", 1)[0]
    if role not in roles:
        raise K.KeyError_(f"{what}: the certificate is {spec.identity}; this command needs an "
                          f"identity of role {' or '.join(roles)}")
    if identity is not None and spec.identity != identity:
        raise K.KeyError_(f"{what}: the certificate is {spec.identity}; this command needs {identity}")
    if swarm is not None and spec.swarm != swarm:
        raise K.KeyError_(f"{what}: the keys are of swarm {spec.swarm}, not {swarm}")
    return Secured(spec, CommandSigner.from_files(spec.cert, spec.key),
                   CommandVerifier.from_files(spec.ca, roster))


_LOOPBACK_NAMES = {"localhost", "ip6-localhost", "ip6-loopback"}


def exposed(endpoints) -> list[str]:
    """The endpoints that reach beyond this host (anything but loopback)."""
    out = []
    for ep in endpoints or ():
        if not ep:
            continue
        proto, _, rest = str(ep).partition("/")
        if proto in ("unixsock-stream", "unixpipe", "serial", "vsock"):
            continue
        host = re.split(r"[?#]", rest, maxsplit=1)[0].rpartition(":")[0].strip("[]")
        try:
            if ipaddress.ip_address(host).is_loopback:
                continue
        except ValueError:
            if host.lower() in _LOOPBACK_NAMES:
                continue
        out.append(str(ep))
    return out


def warn_unsecured(command: str, endpoints, secured: Secured | None, stream=None) -> bool:
    """One warning line when ``command`` listens on or connects to a non-loopback
    endpoint without keys; True when it warned."""
    if secured is not None:
        return False
    wide = exposed(endpoints)
    if not wide:
        return False
    print(f"swarmctl {command}: warning: the Zenoh bus on {', '.join(wide)} is not secured: anyone "
          f"who reaches it can publish states and command the swarm (give --keys DIR or "
          f"bus.security; docs/security.md)", file=stream or sys.stderr, flush=True)
    return True


@dataclass(frozen=True)
class RunKeys:
    """The keys of `swarmctl run --keys DIR`: every vehicle's, and the first operator's
    for the run's own session (it publishes the simulated obstacles and the health)."""

    directory: str
    swarm: str

    def __post_init__(self):
        d = Path(self.directory)
        if not d.is_dir():
            raise K.KeyError_(f"--keys {d}: no such directory")
        roster = K.load_roster(d / K.ROSTER)
        if roster.swarm != self.swarm:
            raise K.KeyError_(f"--keys {d}: the keys are of swarm {roster.swarm}, not {self.swarm}")

    @property
    def hub(self) -> Secured:
        ops = sorted(p.stem for p in Path(self.directory).glob("operator-*.key"))
        if not ops:
            raise K.KeyError_(f"--keys {self.directory}: no operator key (the run's session "
                              f"publishes obstacles and health as an operator)")
        return self._of(ops[0], ("operator",))

    def announced(self) -> dict:
        """What the run tells its operators of its CA and roster (OUT/zenoh.json)."""
        from .admission import run_security_info
        d = Path(self.directory)
        return run_security_info(str(d / "ca.pem"), str(d / K.ROSTER))

    def vehicle(self, vehicle_id: int) -> Secured:
        return self._of(f"vehicle-{int(vehicle_id)}", ("vehicle",))

    def _of(self, ident: str, roles) -> Secured:
        return resolve(self.directory, ident, roles, swarm=self.swarm)
