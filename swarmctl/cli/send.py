"""How an operator command reaches the swarm: one Zenoh session and status board
(``Connection``), the command sent to every agent and resent, with the same request
id, to those that did not answer, each reply printed in one line."""
from __future__ import annotations

import asyncio
import time

from . import inputs
from .discovery import _config, resolve, run_security, run_vehicles
from .errors import UsageError

# A repeat: the vehicle is already where the command would take it. Every command
# reports it the same way ("already <phase>", exit 0), whether the agent refused it
# as not applicable (land while landing) or accepted it as a no-op (stop while landing).
ALREADY = {"land": ("land", "landed"), "stop": ("land", "landed"), "hold": ("hold",),
            "resume": ("formation",), "takeoff": ("takeoff", "ready", "formation")}


# ------------------------------------------------------------------ Zenoh edge
class Connection:
    """Session + status board of one operator command (``async with``)."""

    def __init__(self, swarm: str, endpoints: list[str], timeout_s: float, security=None,
                 expected: tuple[int, ...] = ()):
        self.swarm, self.endpoints, self.timeout_s = swarm, endpoints, timeout_s
        self.security = security          # security.setup.Secured, or None (plain bus)
        # the vehicles the config (or the run's zenoh.json) names: discovery waits for
        # each of them, not only for the statuses to settle (under a slow simulation a
        # vehicle's status can come later than the settle time and be silently skipped)
        self.expected = tuple(sorted(set(expected)))
        self.session = None
        self.board = None

    async def __aenter__(self) -> "Connection":
        from ..bus.monitor import StatusBoard
        from ..bus.session import SessionSpec, open_session
        secured = [ep for ep in self.endpoints if ep.startswith("tls/")]
        if secured and self.security is None:
            raise UsageError(f"swarm {self.swarm} is secured ({secured[0]}): give --keys DIR "
                             f"with an operator's key (docs/security.md)")
        await self._reachable()
        spec = SessionSpec(connect=tuple(self.endpoints),
                           security=self.security.spec if self.security else None)
        try:
            self.session = await asyncio.to_thread(open_session, spec)
        except Exception as exc:
            raise UsageError(f"cannot open a Zenoh session to {', '.join(self.endpoints)}: "
                             f"{inputs.zenoh_error_text(exc)}") from None
        self.board = StatusBoard(self.session, self.swarm)
        await self.board.__aenter__()
        return self

    async def _reachable(self) -> None:
        """A TCP endpoint that refuses or does not answer is said so (Zenoh itself
        would only retry in the background, and the CLI hear nothing)."""
        why = {}
        for ep in self.endpoints:
            proto, _, addr = ep.partition("/")
            if proto != "tcp":
                return                                   # cannot pre-check: let Zenoh try
            host, _, port = addr.split("?")[0].split("#")[0].rpartition(":")
            try:
                async with asyncio.timeout(min(self.timeout_s, 3.0)):
                    _, w = await asyncio.open_connection(host.strip("[]"), int(port))
                w.close()
                return                                   # one endpoint answers: enough
            except ConnectionRefusedError:
                why[ep] = "connection refused"
            except (TimeoutError, asyncio.TimeoutError):
                why[ep] = f"no answer in {min(self.timeout_s, 3.0):g} s"
            except OSError as exc:
                why[ep] = exc.strerror or str(exc)
        raise UsageError(f"swarm {self.swarm}: cannot connect to "
                         + "; ".join(f"{ep}: {w}" for ep, w in why.items())
                         + "; is the `swarmctl run` (or the Zenoh router) up?")

    async def __aexit__(self, *exc) -> None:
        if self.board is not None:
            await self.board.__aexit__(*exc)
        if self.session is not None:
            await asyncio.to_thread(self.session.close)

    async def discover(self, settle_s: float = 0.8) -> list[int]:
        """Vehicle ids heard; waits for the first status, then until no new one for
        settle_s, or (with ``expected``) until every expected vehicle is heard or the
        timeout passes."""
        t_end = time.monotonic() + self.timeout_s
        last_n, last_change = 0, time.monotonic()
        while time.monotonic() < t_end:
            n = len(self.board.statuses)
            if n != last_n:
                last_n, last_change = n, time.monotonic()
            if self.expected:
                if set(self.expected) <= set(self.board.statuses):
                    break
            elif n and time.monotonic() - last_change >= settle_s:
                break
            await asyncio.sleep(0.05)
        if not self.board.statuses:
            info = self.session.info
            linked = bool(list(info.peers_zid()) + list(info.routers_zid()))
            if self.security is None and not linked:
                raise UsageError(f"swarm {self.swarm}: {', '.join(self.endpoints)} takes TCP but "
                                 f"no Zenoh session came up: a secured swarm? (give --keys DIR)")
            if self.security is not None:
                raise UsageError(await self._unheard_secured(linked))
            raise UsageError(f"swarm {self.swarm} not reachable at {', '.join(self.endpoints)}: "
                             f"connected, but no vehicle status of swarm {self.swarm} heard in "
                             f"{self.timeout_s:g} s (wrong --swarm, or no agent running?)")
        return sorted(self.board.statuses)

    async def _unheard_secured(self, linked: bool) -> str:
        """Nothing heard on a secured bus: what the client can tell of why. Zenoh closes a
        link the listener refuses without saying why, so a TLS handshake of our own asks
        the first ``tls/`` endpoint (security/admission.py)."""
        from ..security.admission import probe
        ident, eps = self.security.identity, ", ".join(self.endpoints)
        tls = [ep for ep in self.endpoints if ep.startswith("tls/")]
        why = None if not tls else await asyncio.to_thread(probe, tls[0], self.security.spec,
                                                           min(self.timeout_s, 3.0))
        if why is not None:
            return f"swarm {self.swarm}: TLS admission failed for {ident}: {why}"
        if not linked:
            return (f"swarm {self.swarm}: TLS admission failed for {ident} at {eps}: the session "
                    f"was closed (refused by TLS admission: a certificate of another CA or CA "
                    f"generation, an expired one, or a clock far off)")
        return (f"swarm {self.swarm}: connected over TLS to {eps} as {ident}, but no vehicle "
                f"status heard in {self.timeout_s:g} s: the swarm's access control does not "
                f"admit {ident} (revoked or replaced in the swarm's roster: its swarm.json is "
                f"newer than yours), or no agent is running")

    async def command(self, command: str, args: dict, vehicles: list[int] | None,
                      precheck=None, before_send=None) -> list:
        """Send to ``*`` (or each listed vehicle); retry silent ones; replies by vehicle id.
        ``precheck(known_ids, board)`` runs after discovery and before anything is sent,
        then ``await before_send(connection, target_ids)`` returns the args to send."""
        from ..bus.commands import new_request_id, request_command
        known = await self.discover()
        # a broadcast also goes to the expected vehicles not heard: they are sent the
        # command by id and, silent, reported as "no answer" (exit 1), never skipped
        targets = sorted(set(known) | set(self.expected)) if not vehicles else vehicles
        for v in targets:
            if v not in known and v not in self.expected:
                raise UsageError(f"unknown vehicle {v}: swarm {self.swarm} has "
                                 f"{', '.join(map(str, known))}")
        if precheck is not None:
            precheck(known, self.board)
        if before_send is not None:
            args = await before_send(self, targets)
        replies = {}
        first = "*" if not vehicles else None
        rid = new_request_id()   # one id for the command and its resends: agents act once
        for attempt in range(3):
            missing = [v for v in targets if v not in replies]
            if not missing:
                break
            sends = [first] if (attempt == 0 and first) else missing
            outs = await asyncio.gather(*(request_command(self.session, self.swarm, t, command,
                                                          args, timeout_s=2.0, request_id=rid,
                                                          signer=self.security and self.security.signer)
                                          for t in sends))
            for out in outs:
                for r in out.replies:
                    vid = int(r.target) if str(r.target).isdigit() else r.target
                    if vid in targets:
                        replies.setdefault(vid, r)
            if len(replies) < len(targets):
                await asyncio.sleep(0.3)
        return [(v, replies.get(v)) for v in targets]


def run_one_line(coro):
    try:
        return asyncio.run(coro)
    except UsageError:
        raise
    except Exception as e:   # one line, never a traceback
        text = str(e).splitlines()[0] if str(e) else ""
        raise UsageError(f"{type(e).__name__}: {text}") from None


def repeat_phase(command: str, rep) -> str | None:
    """The phase a repeated command found the vehicle already in, else None."""
    phase = (rep.data or {}).get("phase") if isinstance(rep.data, dict) else None
    if rep.reason.startswith("already "):
        return rep.reason[len("already "):]
    if not rep.accepted and phase in ALREADY.get(command, ()):
        return phase
    return None


def report_replies(command: str, results: list) -> int:
    bad = 0
    for vid, rep in results:
        if rep is None:
            print(f"vehicle {vid}: {command}: no answer")
            bad += 1
        elif repeat_phase(command, rep) is not None:
            print(f"vehicle {vid}: {command}: already {repeat_phase(command, rep)} (nothing to do)")
        elif rep.accepted:
            print(f"vehicle {vid}: {command}: accepted{': ' + rep.reason if rep.reason else ''}")
        else:
            print(f"vehicle {vid}: {command}: refused: {rep.reason}")
            bad += 1
    return 0 if bad == 0 else 1


def send_command(args, command: str, payload: dict, vehicles=None, precheck=None,
                 before_send=None) -> int:
    from ..bus.commands import CommandArgsError, check_args
    try:
        check_args(command, payload)      # the agents' own argument rules, checked here first
    except CommandArgsError as exc:
        raise UsageError(f"{' '.join(filter(None, (args.command, getattr(args, 'action', None))))}: "
                         f"{exc}") from None
    swarm, eps = resolve(args)

    async def go():
        async with Connection(swarm, eps, args.timeout, security_of(args, swarm),
                              expected_vehicles(args)) as c:
            return await c.command(command, payload, vehicles, precheck, before_send)
    return report_replies(command, run_one_line(go()))


def expected_vehicles(args) -> tuple[int, ...]:
    """The vehicle ids an operator command should reach: the --config's vehicles, else
    those the run's zenoh.json lists (``--run-dir`` or the one live run), else none
    (then discovery settles on what it hears)."""
    cfg = _config(args)
    if cfg is not None:
        return tuple(v.id for v in cfg.vehicles)
    return run_vehicles(args)


def security_of(args, swarm: str, roles=("operator",)):
    """The keys of this command (--keys / --identity, else the config's bus.security)."""
    from ..security.keys import KeyError_
    from ..security.setup import resolve
    from ..security.admission import local_refusal
    cfg = _config(args)
    try:
        secured = resolve(args.keys, args.identity, roles, swarm=swarm,
                          bus_security=cfg.bus.security if cfg is not None else None,
                          config_path=args.config)
        why = None if secured is None else local_refusal(secured.spec, run_security(args))
    except KeyError_ as exc:
        raise UsageError(str(exc)) from None
    if why is not None:
        raise UsageError(f"swarm {swarm}: TLS admission would fail for {secured.identity}: {why}")
    return secured
