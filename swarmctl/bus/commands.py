"""Operator commands over Zenoh queryables: request -> accept/refuse + reason.

An agent serves ``swarmctl/<swarm>/cmd/<id>/*`` with ``serve_commands``; the
operator CLI asks with ``request`` / ``request_command``, addressing one
vehicle (``cmd/3/land``) or all (``cmd/*/land``, one reply per agent).

Zenoh calls the queryable on its own thread; we hand the query to the
asyncio loop (``call_soon_threadsafe``), run the handler there (bounded by
``handler_timeout_s``) and reply from the loop; replying later than the
callback is allowed as long as the ``Query`` object is kept alive.  Every
path replies: malformed request, handler error and handler timeout are
refusals with a reason.  ``request`` never waits longer than ``timeout_s``
(plus a small margin) and never raises on silence: nobody answering gives
an empty ``RequestOutcome`` with ``timed_out`` telling whether Zenoh had to
wait for a silent queryable.
"""
from __future__ import annotations

import asyncio
import dataclasses
import inspect
import math
import re
import uuid
from dataclasses import dataclass
from typing import Any, Awaitable, Callable, Union

import zenoh

from . import records
from .codec import DecodeError
from .records import CommandReply, CommandRequest
from .session import cmd_key, target_cmd_key

Handler = Callable[[CommandRequest], Union[CommandReply, Awaitable[CommandReply]]]


# ------------------------------------------------------------------ argument rules
class CommandArgsError(ValueError):
    """A command's arguments malformed (before any agent state is looked at)."""


_OBSTACLE_ID_RE = re.compile(r"^[A-Za-z0-9_-]{1,16}$")
MAX_BLEND_S = 3600.0


def _number(args: dict, key: str, *, low: float | None = None, low_open: bool = False) -> None:
    x = args.get(key)
    if x is None:
        return
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise CommandArgsError(f"{key}: {x!r} is not a finite number")
    if low is not None and (x <= low if low_open else x < low):
        raise CommandArgsError(f"{key} = {x:g} must be {'>' if low_open else '>='} {low:g}")


def _point(x, what: str) -> None:
    if (not isinstance(x, (list, tuple)) or len(x) != 3
            or any(isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c)
                   for c in x)):
        raise CommandArgsError(f"{what}: expected [x, y, z] of finite numbers, got {x!r}")


def pair_ids(name: str) -> tuple[int, int]:
    """``"1-2"`` -> (1, 2): the one pair notation of the CLI, configs and replies."""
    a, sep, b = str(name).strip().partition("-")
    if not sep or not a.strip().isdigit() or not b.strip().isdigit():
        raise CommandArgsError(f"pair {name!r}: expected I-J with two vehicle ids, e.g. 1-2")
    i, j = int(a), int(b)
    if i == j:
        raise CommandArgsError(f"pair {name!r}: a vehicle cannot pair with itself")
    return i, j


SHAPE_PRESETS = ("line", "ring", "grid", "wedge")


def _formation_set(args: dict) -> None:
    given = [k for k in ("distance_m", "pairs", "shape", "preset") if args.get(k) is not None]
    if len(given) != 1:
        raise CommandArgsError("give exactly one of distance_m, pairs, shape, preset")
    if args.get("preset") is not None:
        pre = args["preset"]
        if not isinstance(pre, dict) or pre.get("type") not in SHAPE_PRESETS:
            raise CommandArgsError(f"preset: type must be one of {', '.join(SHAPE_PRESETS)}")
        _number(pre, "spacing_m", low=0.0, low_open=True)
        if pre.get("spacing_m") is None:
            raise CommandArgsError("preset: spacing_m is needed")
        _number(pre, "heading_deg")
    _number(args, "distance_m", low=0.0, low_open=True)
    if args.get("pairs") is not None:
        pairs = args["pairs"]
        if not isinstance(pairs, dict) or not pairs:
            raise CommandArgsError("pairs must be a non-empty mapping 'I-J' -> metres")
        for name, d in pairs.items():
            pair_ids(name)
            _number({f"pair {name}": d}, f"pair {name}", low=0.0, low_open=True)
    if args.get("shape") is not None:
        shape = args["shape"]
        if not isinstance(shape, dict) or not shape:
            raise CommandArgsError("shape must map vehicle id -> [x, y, z] offset")
        for name, off in shape.items():
            if not str(name).isdigit():
                raise CommandArgsError(f"shape: {name!r} is not a vehicle id")
            _point(off, f"shape {name}")
    # duration 0 would be a step in d_ij: the blend needs time (its slope is finite)
    _number(args, "duration_s", low=0.0, low_open=True)
    if args.get("duration_s") is not None and args["duration_s"] > MAX_BLEND_S:
        raise CommandArgsError(f"duration_s must be <= {MAX_BLEND_S:g} s")
    _number(args, "delay_s", low=0.0)
    _number(args, "start_s")
    if args.get("start_s") is not None and args.get("delay_s") is not None:
        raise CommandArgsError("give start_s or delay_s, not both")


def _obstacle_id(args: dict) -> None:
    oid = args.get("id")
    if not isinstance(oid, str) or not _OBSTACLE_ID_RE.fullmatch(oid):
        raise CommandArgsError(f"obstacle id {oid!r} must match [A-Za-z0-9_-]{{1,16}}")


def _obstacle_path(args: dict, command: str) -> None:
    has_p, has_w = args.get("position_m") is not None, args.get("waypoints_m") is not None
    if has_p and has_w:
        raise CommandArgsError(f"{command}: give position_m or waypoints_m, not both")
    if has_w:
        pts = args["waypoints_m"]
        if not isinstance(pts, (list, tuple)) or len(pts) < 2:
            raise CommandArgsError(f"{command}: waypoints_m needs at least 2 points "
                                   f"(one point is a --position)")
        for k, pt in enumerate(pts):
            _point(pt, f"waypoints_m[{k}]")
        if args.get("velocity_mps") is not None:
            raise CommandArgsError(f"{command}: velocity_mps goes with position_m; "
                                   f"waypoints_m move at speed_mps")
    elif args.get("speed_mps") is not None or args.get("loop"):
        raise CommandArgsError(f"{command}: speed_mps and loop go with waypoints_m")
    if has_p:
        _point(args["position_m"], "position_m")
    if args.get("velocity_mps") is not None:
        _point(args["velocity_mps"], "velocity_mps")
    _number(args, "speed_mps", low=0.0, low_open=True)
    _number(args, "radius_m", low=0.0)


def _obstacle_add(args: dict) -> None:
    _obstacle_id(args)
    if args.get("position_m") is None and args.get("waypoints_m") is None:
        raise CommandArgsError("obstacle_add: give position_m (with velocity_mps) or waypoints_m")
    _obstacle_path(args, "obstacle_add")


def _obstacle_move(args: dict) -> None:
    _obstacle_id(args)
    if all(args.get(k) is None for k in ("position_m", "velocity_mps", "waypoints_m", "radius_m")):
        raise CommandArgsError("obstacle_move: give at least one of position_m, velocity_mps, "
                               "waypoints_m, radius_m (nothing to change)")
    _obstacle_path(args, "obstacle_move")


def _timing(args: dict) -> None:
    _number(args, "delay_s", low=0.0)
    _number(args, "start_s")
    if args.get("start_s") is not None and args.get("delay_s") is not None:
        raise CommandArgsError("give start_s or delay_s, not both")
    if args.get("from_m") is not None:
        _point(args["from_m"], "from_m")
    _number(args, "speed_mps", low=0.0, low_open=True)


def _formation_goto(args: dict) -> None:
    _point(args.get("goal_m"), "goal_m")
    _timing(args)


def _formation_route(args: dict) -> None:
    pts = args.get("waypoints_m")
    if not isinstance(pts, (list, tuple)) or not pts:
        raise CommandArgsError("waypoints_m: give at least one point [x, y, z]")
    for k, pt in enumerate(pts):
        _point(pt, f"waypoints_m[{k}]")
    if not isinstance(args.get("loop", False), bool):
        raise CommandArgsError("loop must be true or false")
    _timing(args)


def _formation_velocity(args: dict) -> None:
    _point(args.get("velocity_mps"), "velocity_mps")
    if not any(args["velocity_mps"]):
        raise CommandArgsError("velocity_mps must not be zero")
    _number(args, "duration_s", low=0.0, low_open=True)
    if args.get("duration_s") is None:
        raise CommandArgsError("duration_s is needed")
    _timing(args)


def _formation_stop_mission(args: dict) -> None:
    _number(args, "delay_s", low=0.0)
    _number(args, "start_s")
    if args.get("start_s") is not None and args.get("delay_s") is not None:
        raise CommandArgsError("give start_s or delay_s, not both")


def _stop(args: dict) -> None:
    _number(args, "hold_s", low=0.0)
    _number(args, "level_z_m")


_ARG_RULES = {"formation_set": _formation_set, "formation_goto": _formation_goto,
              "formation_route": _formation_route, "formation_velocity": _formation_velocity,
              "formation_stop_mission": _formation_stop_mission,
              "obstacle_add": _obstacle_add,
              "obstacle_move": _obstacle_move, "obstacle_remove": _obstacle_id, "stop": _stop}


def check_args(command: str, args: dict | None) -> None:
    """The argument rules of the operator commands (shape, types, finiteness, what goes
    with what), the same for the CLI before it sends and for an agent before it acts.
    What needs the agent's state (Assumption 2, known vehicles, phases) is the agent's.
    Raises ``CommandArgsError``; commands without rules pass."""
    rule = _ARG_RULES.get(command)
    if rule is None:
        return
    if not isinstance(args, dict):
        raise CommandArgsError(f"{command}: args must be a mapping")
    rule(args)


class CommandServer:
    """A declared command queryable; ``close()`` (or ``async with``) undeclares it."""

    def __init__(self, queryable: zenoh.Queryable, tasks: set) -> None:
        self._queryable = queryable
        self._tasks = tasks

    def close(self) -> None:
        try:
            self._queryable.undeclare()
        except Exception:
            pass
        for t in list(self._tasks):
            t.cancel()

    async def __aenter__(self) -> "CommandServer":
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.close()
        if self._tasks:
            await asyncio.gather(*self._tasks, return_exceptions=True)


def serve_commands(session: zenoh.Session, swarm: str, handler: Handler, *,
                   target: int | str, handler_timeout_s: float = 2.0,
                   loop: asyncio.AbstractEventLoop | None = None,
                   remember: int = 256, verifier=None) -> CommandServer:
    """Serve commands for ``target`` (a vehicle id) of ``swarm``.

    ``handler(request)`` runs on ``loop`` (default: the running loop) and
    returns a ``CommandReply`` (or an awaitable of one); ``target``,
    ``command`` and ``request_id`` of the reply are filled in when empty.

    At most once per request id: an operator resends to vehicles that did not
    answer in time, with the same id; a repeat of an id that is being handled
    waits for that run's reply, a repeat of a handled one gets its reply again
    (the last ``remember`` ids), and the handler runs once. Requests without an
    id are handled every time.

    ``verifier`` (a ``security.signing.CommandVerifier``): only commands signed by
    an operator of the swarm are handled, the request's ``sender`` is the verified
    identity; anything else is refused with the reason (docs/security.md).
    """
    loop = loop or asyncio.get_running_loop()
    tasks: set[asyncio.Task] = set()
    replies: dict[str, asyncio.Future] = {}   # 'command/request id' -> reply (oldest first)

    def finish(query: zenoh.Query, key: str, rep: CommandReply) -> None:
        try:
            query.reply(key, records.encode_reply(rep))
        except Exception:
            pass  # querier gone / session closed: nothing else to do

    async def run(query: zenoh.Query, qkey: str, data: bytes) -> None:
        # The query's key may be a wildcard (cmd/*/land): reply on our concrete key.
        command = qkey.rsplit("/", 1)[-1]
        try:
            key = cmd_key(swarm, target, command)
        except ValueError:  # not a command name we serve: refuse on a key the querier accepts
            key = qkey if "*" not in qkey else target_cmd_key(swarm, target)[:-1] + "invalid"
            command = ""
        sender = None
        if verifier is not None:
            try:
                who, data = verifier.verify(qkey, data)
                sender = who.ident
            except ValueError as e:   # SignatureRefused
                finish(query, key, CommandReply(False, f"refused: {e}", command, "", target))
                return
        try:
            req = records.decode_command(data)
            if sender is not None:
                req = dataclasses.replace(req, sender=sender)
        except DecodeError as e:
            finish(query, key, CommandReply(False, f"bad request: {e}", command, "", target))
            return
        if req.command != command:
            finish(query, key, CommandReply(False, "command in payload does not match key",
                                            command, req.request_id, target))
            return
        rid = f"{req.command}/{req.request_id}" if req.request_id else ""
        if rid and rid in replies:        # a resend: the same answer, not a second run
            finish(query, key, await asyncio.shield(replies[rid]))
            return
        mine = loop.create_future()
        if rid:
            replies[rid] = mine
            while len(replies) > remember:
                replies.pop(next(iter(replies)))
        try:
            rep = await _handle(req, target)
        except asyncio.CancelledError:
            rep = CommandReply(False, "agent shutting down", req.command, req.request_id, target)
            mine.set_result(rep)
            finish(query, key, rep)
            raise
        mine.set_result(rep)
        finish(query, key, rep)

    async def _handle(req: CommandRequest, target) -> CommandReply:
        try:
            check_args(req.command, req.args)
        except CommandArgsError as e:
            return CommandReply(False, f"bad request: {e}", req.command, req.request_id, target)
        try:
            res = handler(req)
            if inspect.isawaitable(res):
                async with asyncio.timeout(handler_timeout_s):
                    res = await res
            if not isinstance(res, CommandReply):
                raise TypeError(f"handler returned {type(res).__name__}, not CommandReply")
            return CommandReply(res.accepted, res.reason, res.command or req.command,
                                res.request_id or req.request_id,
                                res.target if res.target != "" else target, res.data)
        except asyncio.TimeoutError:
            return CommandReply(False, "handler timeout", req.command, req.request_id, target)
        except asyncio.CancelledError:
            raise
        except Exception as e:  # the handler's bug must not leave the operator hanging
            return CommandReply(False, f"handler error: {type(e).__name__}: {e}"[:200],
                                req.command, req.request_id, target)

    def start(query: zenoh.Query, key: str, data: bytes) -> None:
        t = loop.create_task(run(query, key, data))
        tasks.add(t)
        t.add_done_callback(tasks.discard)

    def on_query(query: zenoh.Query) -> None:  # Zenoh thread: copy out, hand over
        try:
            key = str(query.key_expr)
            data = query.payload.to_bytes() if query.payload is not None else b""
            loop.call_soon_threadsafe(start, query, key, data)
        except RuntimeError:
            pass

    qable = session.declare_queryable(target_cmd_key(swarm, target), on_query)
    return CommandServer(qable, tasks)


@dataclass(frozen=True)
class RequestOutcome:
    """What came back: decoded replies, errors (undecodable replies, Zenoh
    reply errors) and whether a queryable stayed silent until the timeout."""

    replies: tuple[CommandReply, ...]
    errors: tuple[str, ...] = ()
    timed_out: bool = False

    @property
    def accepted(self) -> bool:
        """At least one reply and every reply accepted."""
        return bool(self.replies) and all(r.accepted for r in self.replies)


async def request(session: zenoh.Session, key: str, payload: bytes, timeout_s: float = 2.0,
                  *, max_replies: int = 1024) -> RequestOutcome:
    """Send a query on ``key`` with ``payload`` and gather the replies.

    Returns when Zenoh finishes the query (all answered, none matching, or
    ``timeout_s`` elapsed); bounded by ``timeout_s + 1 s`` in any case.
    """
    loop = asyncio.get_running_loop()
    done: asyncio.Future = loop.create_future()
    raw: list[tuple[bytes | None, bytes | None]] = []

    def add(item: tuple[bytes | None, bytes | None]) -> None:
        if len(raw) < max_replies:
            raw.append(item)

    def finish() -> None:
        if not done.done():
            done.set_result(None)

    def on_reply(reply: zenoh.Reply) -> None:  # Zenoh thread
        try:
            ok = reply.ok
            item = (ok.payload.to_bytes(), None) if ok is not None else (
                None, reply.err.payload.to_bytes() if reply.err is not None else b"error")
            loop.call_soon_threadsafe(add, item)
        except RuntimeError:
            pass

    def on_done() -> None:  # Zenoh thread, after the last reply
        try:
            loop.call_soon_threadsafe(finish)
        except RuntimeError:
            pass

    session.get(key, zenoh.handlers.Callback(on_reply, on_done), payload=payload,
                target=zenoh.QueryTarget.ALL,
                consolidation=zenoh.ConsolidationMode.NONE,
                timeout=float(timeout_s))
    await asyncio.wait({done}, timeout=timeout_s + 1.0)
    bounded = not done.done()   # Zenoh never finished the query: our own bound hit
    await asyncio.sleep(0)  # let replies scheduled just before 'done' land
    replies, errors, timed_out = [], [], bounded
    for ok, err in raw:
        if ok is not None:
            try:
                replies.append(records.decode_reply(ok))
            except DecodeError as e:
                errors.append(f"undecodable reply: {e}")
        else:
            text = (err or b"").decode("utf-8", "replace")
            if text.lower() == "timeout":
                timed_out = True
            errors.append(text)
    return RequestOutcome(tuple(replies), tuple(errors), timed_out)


def new_request_id() -> str:
    return uuid.uuid4().hex[:12]


async def request_command(session: zenoh.Session, swarm: str, target: int | str,
                          command: str, args: dict[str, Any] | None = None,
                          timeout_s: float = 2.0, request_id: str | None = None,
                          signer=None) -> RequestOutcome:
    """Send ``command`` to vehicle ``target`` (``"*"``: every agent). Resend with the
    same ``request_id``: an agent that already handled it answers again without
    acting twice (see :func:`serve_commands`). Malformed args raise
    ``CommandArgsError`` before anything is sent (:func:`check_args`). ``signer``
    (a ``security.signing.CommandSigner``) signs the payload for a secured swarm."""
    check_args(command, args)
    key = cmd_key(swarm, target, command)
    req = CommandRequest(command, request_id or new_request_id(), dict(args or {}),
                         **({"sender": signer.identity} if signer is not None else {}))
    payload = records.encode_command(req)
    if signer is not None:
        payload = signer.sign(key, payload)
    return await request(session, key, payload, timeout_s)
