"""The reference flight of the real-autopilot tier, flown once per autopilot by three
``swarmctl agent`` processes: take-off and formation, a head-on operator obstacle, a
breach-induced hold and a second obstacle 20 s into it, the operator's hold, a
``formation goto``, one agent stopped with Ctrl-C and a new one started under its
flying vehicle, stop. Every figure is taken from the autopilots' own telemetry
(:class:`harness.Truth`), never from the agents."""
from __future__ import annotations

import json
import math
import re
import signal
import time
from dataclasses import asdict, dataclass, field

import yaml

from harness import Swarm, closest_approach, obstacle_t0_s

D_IJ_M = 40.0
DELTA_O_M = 5.0
OBSTACLE_SPEED_MPS = 20.0
HOLD_OBSTACLE_SPEED_MPS = 16.0
GOTO_OFFSET_M = (20.0, 10.0, 0.0)
GOTO_SPEED_MPS = 4.0
GOTO_SETTLE_S = 30.0


@dataclass
class FlightRecord:
    """What one reference flight measured, step by step; ``errors[step]`` says why a
    step could not be flown (the later steps then have no record)."""
    formation_pairs_m: dict | None = None
    guaranteed_mps: dict | None = None      # vehicle -> its agent's guaranteed_obstacle_mps
    obstacle: dict | None = None           # vehicle -> closest approach (m) by the truth
    breach_hold: dict | None = None        # the vehicle put on hold by a breach
    hold_obstacle_m: float | None = None   # the second obstacle's closest approach to it
    hold_drift: dict | None = None         # vehicle -> (horizontal m, vertical m) in 20 s
    goto: dict | None = None
    adopt: dict | None = None              # the vehicle whose agent was restarted in flight
    stop: dict | None = None
    errors: dict = field(default_factory=dict)
    logs: dict = field(default_factory=dict)


def _plain(x):
    """JSON-ready: tuple keys (pairs) as "1-2"."""
    if isinstance(x, dict):
        return {("-".join(map(str, k)) if isinstance(k, tuple) else str(k)): _plain(v)
                for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    return x


def reference_config(src, dest, airframe: str | None = None, brake_fraction: float | None = None,
                     formation: dict | None = None, **mission) -> None:
    """configs/paper-6dof.yaml without its scenario obstacles (the operator adds them),
    with the airframe preset of the vehicle flown (its mass, thrust and drag: what the
    barriers plan with), the safety layer's braking share and ``formation`` / ``mission``
    fields over the config's."""
    cfg = yaml.safe_load(open(src))
    cfg.pop("obstacles", None)
    cfg.pop("cases", None)
    cfg.pop("default_case", None)
    if airframe is not None:
        cfg["airframe"] = airframe
    if brake_fraction is not None:
        cfg["controller"].setdefault("safety", {})["brake_fraction"] = brake_fraction
    cfg["formation"].update(formation or {})
    cfg.setdefault("mission", {}).update(mission)
    with open(dest, "w") as f:
        yaml.safe_dump(cfg, f)


def _centroid(p: dict) -> tuple:
    return tuple(sum(q[k] for q in p.values()) / len(p) for k in range(3))


def _speeds_below(swarm: Swarm, v_mps: float) -> bool:
    out = True
    for vid in swarm.truth.vehicles:
        s = swarm.truth.latest(vid)
        out &= s is not None and math.hypot(*s.v_enu_mps) < v_mps
    return out


def wait_formation(swarm: Swarm, tol_m: float, timeout_s: float, hold_s: float = 0.0,
                   speed_mps: float = 1.0) -> dict:
    """Until every pair is within ``tol_m`` of d_ij and every vehicle slower than
    ``speed_mps``, continuously for ``hold_s``; returns the pairs then."""
    since = [None]

    def settled():
        d = swarm.truth.pair_distances()
        ok = bool(d) and all(abs(x - D_IJ_M) <= tol_m for x in d.values()) and \
            _speeds_below(swarm, speed_mps)
        if not ok:
            since[0] = None
            return None
        since[0] = since[0] or time.monotonic()
        return d if time.monotonic() - since[0] >= hold_s else None
    return swarm.wait("the 40 m formation by the autopilots' positions", settled, timeout_s,
                      poll_s=0.2)


def head_on(swarm: Swarm, oid: str, vid: int, speed_mps: float, from_m: float,
            watch_s: float) -> dict:
    """An operator point obstacle flown head-on at vehicle ``vid`` from ``from_m`` away,
    horizontally from outside the formation; returns each vehicle's closest approach by
    the truth (the obstacle's path in each agent's vehicle time, as it evaluates it)."""
    p = swarm.truth.positions()
    c = _centroid(p)
    ux, uy = p[vid][0] - c[0], p[vid][1] - c[1]
    norm = math.hypot(ux, uy) or 1.0
    ux, uy = ux / norm, uy / norm
    start = (p[vid][0] + from_m * ux, p[vid][1] + from_m * uy, p[vid][2])
    vel = (-speed_mps * ux, -speed_mps * uy, 0.0)
    offsets = {v: swarm.log_size(v) for v in swarm.truth.vehicles}
    t_wall = time.time()
    r = swarm.operator("obstacle", "add", oid, "--position=" + ",".join(f"{x:.2f}" for x in start),
                       "--velocity=" + ",".join(f"{x:.2f}" for x in vel))
    assert r.returncode == 0, r.stdout + r.stderr
    time.sleep(watch_s)
    swarm.operator("obstacle", "remove", oid)
    out = {}
    for v in swarm.truth.vehicles:
        t0 = obstacle_t0_s(swarm.agent_log(v)[offsets[v]:], oid)
        out[v] = closest_approach(swarm.truth.since(v, t_wall), t0, start, vel)[0]
    return out


def hold_drift(swarm: Swarm, hold_s: float) -> dict:
    before = swarm.truth.positions()
    r = swarm.operator("hold")
    assert r.returncode == 0, r.stdout + r.stderr
    time.sleep(1.0)             # the hand-over's transient is the hold's, not drift
    start = swarm.truth.positions()
    time.sleep(hold_s)
    end = swarm.truth.positions()
    r = swarm.operator("resume")
    assert r.returncode == 0, r.stdout + r.stderr
    return {v: (math.hypot(end[v][0] - start[v][0], end[v][1] - start[v][1]),
                abs(end[v][2] - start[v][2]), math.dist(before[v], end[v]))
            for v in end}


def fly(swarm: Swarm, rec: FlightRecord) -> FlightRecord:
    return fly_steps(swarm, rec, [("formation", _formation), ("obstacle", _obstacle),
                                  ("breach_hold", _breach_hold), ("hold", _hold),
                                  ("goto", _goto), ("adopt", _adopt), ("stop", _stop)])


def fly_steps(swarm: Swarm, rec, steps):
    """Start the autopilots and agents, fly ``steps`` ((name, step(swarm, rec)), ...) in
    order until one fails (``rec.errors[name]``: the later ones need its state), stop
    everything and write ``record.json`` beside the flight's logs."""
    try:
        swarm.start_autopilots()
        swarm.start_agents()
        for name, step in steps:
            try:
                step(swarm, rec)
            except Exception as exc:      # the later steps need this one's state
                rec.errors[name] = f"{type(exc).__name__}: {exc}"
                break
    finally:
        swarm.stop()
        rec.logs = {v: swarm.agent_log(v) for v in swarm.agents}
        (swarm.workdir / "record.json").write_text(json.dumps(
            _plain({k: v for k, v in asdict(rec).items() if k != "logs"}), indent=1,
            default=str))
    return rec


def _formation(swarm: Swarm, rec: FlightRecord) -> None:
    rec.formation_pairs_m = wait_formation(swarm, 1.0, 240.0, hold_s=3.0, speed_mps=0.5)
    r = swarm.operator("status", "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    rows = [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")]
    rec.guaranteed_mps = {row["vehicle"]: row.get("guaranteed_obstacle_mps") for row in rows}


def _obstacle(swarm: Swarm, rec: FlightRecord) -> None:
    rec.obstacle = head_on(swarm, "headon", 1, OBSTACLE_SPEED_MPS, 70.0, 7.0)
    wait_formation(swarm, 1.5, 90.0)


def _breach_hold(swarm: Swarm, rec: FlightRecord) -> None:
    """A breach made certain (an obstacle 7 m away closing at 15 m/s: inside delta_o in
    0.13 s, faster than any vehicle brakes) puts vehicle 2 on hold; 20 s later a second
    obstacle comes head-on at it."""
    vid = 2
    off = swarm.log_size(vid)
    rec.breach_hold = {"vehicle": vid}
    for _ in range(3):   # the CLI checks against the status line (1-2 Hz): a moving vehicle
        p = swarm.truth.positions()   # may be refused as "inside delta_o"; place it again
        c = _centroid(p)
        ux, uy = p[vid][0] - c[0], p[vid][1] - c[1]
        norm = math.hypot(ux, uy)
        ux, uy = ux / norm, uy / norm
        start = (p[vid][0] + 7.0 * ux, p[vid][1] + 7.0 * uy, p[vid][2])
        r = swarm.operator("obstacle", "add", "breach",
                           "--position=" + ",".join(f"{x:.2f}" for x in start),
                           "--velocity=" + ",".join(f"{x:.2f}" for x in (-15 * ux, -15 * uy, 0.0)))
        if r.returncode == 0 or "inside delta_o" not in r.stderr:
            break
        time.sleep(1.0)
    assert r.returncode == 0, r.stdout + r.stderr
    m = swarm.wait_log(vid, r"formation -> hold \(invariant_breach\)", 10.0, off)
    rec.breach_hold["breach_line"] = swarm.agent_log(vid)[off:m.end()].splitlines()[-2:]
    swarm.operator("obstacle", "remove", "breach")
    time.sleep(20.0)
    rec.breach_hold["phase_log"] = swarm.agent_log(vid)[off:]
    rec.hold_obstacle_m = head_on(swarm, "second", vid, HOLD_OBSTACLE_SPEED_MPS, 70.0, 7.0)[vid]
    r = swarm.operator("resume", "--vehicle", str(vid))
    assert r.returncode == 0, r.stdout + r.stderr
    wait_formation(swarm, 1.5, 120.0)


def _hold(swarm: Swarm, rec: FlightRecord) -> None:
    rec.hold_drift = hold_drift(swarm, 20.0)
    wait_formation(swarm, 1.5, 60.0)


def _goto(swarm: Swarm, rec: FlightRecord) -> None:
    c = _centroid(swarm.truth.positions())
    goal = tuple(c[k] + GOTO_OFFSET_M[k] for k in range(3))
    r = swarm.operator("formation", "goto", ",".join(f"{x:.2f}" for x in goal),
                       "--speed", f"{GOTO_SPEED_MPS:g}")
    assert r.returncode == 0, r.stdout + r.stderr
    route_s = math.dist(c, goal) / GOTO_SPEED_MPS
    time.sleep(route_s + 20.0)
    end = _centroid(swarm.truth.positions())
    rec.goto = {"goal": goal, "centroid": end, "error_m": math.dist(goal, end),
                "pairs_at_arrival_m": swarm.truth.pair_distances(), "reply": r.stdout}
    # PX4's 3-D triangle heaves a little after a move: the pairs are judged once they are
    # back within the tolerance, at most GOTO_SETTLE_S later (None: never)
    t0 = time.monotonic()
    try:
        rec.goto["pairs_m"] = wait_formation(swarm, 1.5, GOTO_SETTLE_S)
        rec.goto["settled_after_s"] = time.monotonic() - t0
    except TimeoutError:
        rec.goto["pairs_m"] = None


ADOPT_VEHICLE = 3                 # not 1: the others' Zenoh endpoint is vehicle 1's agent
AUTOPILOT_HOLD = {"px4": (4 << 16) | (3 << 24), "ardupilot": 4}   # AUTO.LOITER, GUIDED
ADOPT_WATCH_S = 5.0


def _adopt(swarm: Swarm, rec: FlightRecord) -> None:
    """Ctrl-C of vehicle 3's agent leaves it in the autopilot's own hold; a new agent
    process for it must adopt it airborne (its hold), not take it for landed. Its height
    is watched by the truth from the Ctrl-C to ADOPT_WATCH_S after the adoption."""
    vid = ADOPT_VEHICLE
    z0 = swarm.truth.latest(vid).p_enu_m[2]
    t0 = time.time()
    first = swarm.agents[vid]
    first.send_signal(signal.SIGINT)
    first.wait(timeout=20.0)
    lines = swarm.agent_log(vid).strip().splitlines()
    rec.adopt = {"vehicle": vid, "exit_line": lines[-1] if lines else ""}
    deadline = time.monotonic() + 10.0
    while swarm.truth.vehicles[vid].custom_mode != AUTOPILOT_HOLD[swarm.flavour]:
        assert time.monotonic() < deadline, f"not in the autopilot's hold: {lines[-3:]}"
        time.sleep(0.1)
    rec.adopt["alone_s"] = time.time() - t0
    off = swarm.log_size(vid)
    swarm.start_agent(vid, again=True)
    m = swarm.wait_log(vid, r"adopted an airborne vehicle at .*", 60.0, off)
    rec.adopt["adopted"] = m.group(0)
    swarm.wait_log(vid, r"the agent holds at .* with the safety layer on", 30.0, off)
    time.sleep(ADOPT_WATCH_S)
    r = swarm.operator("status", "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    rows = {row["vehicle"]: row for row in map(json.loads, re.findall(r"^\{.*$", r.stdout, re.M))}
    rec.adopt["status"] = {k: rows[vid].get(k) for k in ("state", "mode", "armed",
                                                        "height_above_home_m")}
    zs = [s.p_enu_m[2] for s in swarm.truth.since(vid, t0)]
    rec.adopt["height_change_m"] = max(abs(z - z0) for z in zs)
    rec.adopt["phase_log"] = swarm.agent_log(vid)[off:]


def _stop(swarm: Swarm, rec: FlightRecord) -> None:
    r = swarm.operator("stop")
    assert r.returncode == 0, r.stdout + r.stderr
    t0 = time.time()
    closest = [math.inf]

    def landed():
        d = swarm.truth.pair_distances()
        if d:
            closest[0] = min(closest[0], min(d.values()))
        return all(not vt.armed for vt in swarm.truth.vehicles.values()) and \
            time.time() - t0 > 3.0
    swarm.wait("every vehicle landed and disarmed", landed, 120.0)
    rec.stop = {"closest_pair_m": closest[0],
                "rel_alt_m": {v: swarm.truth.latest(v).rel_alt_m for v in swarm.truth.vehicles}}


@dataclass
class WindRecord:
    """What the flight in a breeze measured (the autopilots' truth)."""
    formation_pairs_m: dict | None = None
    drift_60s_m: float | None = None       # the centroid's largest excursion over 60 s
    pairs_during_m: tuple | None = None    # (min, max) of every pair over those 60 s
    ceiling: dict | None = None            # the escape under the fence (_escape_under_ceiling)
    goto: dict | None = None
    stop: dict | None = None
    errors: dict = field(default_factory=dict)
    logs: dict = field(default_factory=dict)


def _rest_drift(swarm: Swarm, rec: WindRecord, hold_s: float = 60.0) -> None:
    c0 = _centroid(swarm.truth.positions())
    worst, lo, hi = 0.0, math.inf, 0.0
    t_end = time.monotonic() + hold_s
    while time.monotonic() < t_end:
        p = swarm.truth.positions()
        if p:
            worst = max(worst, math.dist(c0, _centroid(p)))
            d = swarm.truth.pair_distances().values()
            lo, hi = min(lo, min(d)), max(hi, max(d))
        time.sleep(0.25)
    rec.drift_60s_m, rec.pairs_during_m = worst, (lo, hi)


def _escape_under_ceiling(swarm: Swarm, rec: WindRecord, band_m=(25.0, 35.0),
                          speed_mps: float = 12.0, below_m: float = 2.0,
                          watch_s: float = 45.0) -> None:
    """The ceiling each agent flies under, as status reports it (the autopilot's fence,
    read at connect), then an operator point obstacle flown at the highest vehicle from
    40 m outside the formation, ``below_m`` under its altitude: each vehicle's heights
    above home by its autopilot (before, highest, lowest), the closest approach, and how
    long after it the last vehicle was outside the altitude band."""
    r = swarm.operator("status", "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    rows = [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")]
    out = {"status": {row["vehicle"]: {k: row.get(k) for k in ("max_height_m", "ceiling_source",
                                                               "altitude_band_m")}
                      for row in rows}}
    rec.ceiling = out
    p = swarm.truth.positions()
    before = {v: swarm.truth.latest(v).rel_alt_m for v in p}
    top = max(p, key=lambda v: p[v][2])
    c = _centroid(p)
    ux, uy = p[top][0] - c[0], p[top][1] - c[1]
    norm = math.hypot(ux, uy) or 1.0
    ux, uy = ux / norm, uy / norm
    start = (p[top][0] + 40.0 * ux, p[top][1] + 40.0 * uy, p[top][2] - below_m)
    vel = (-speed_mps * ux, -speed_mps * uy, 0.0)
    offsets = {v: swarm.log_size(v) for v in swarm.truth.vehicles}
    t_wall = time.time()
    r = swarm.operator("obstacle", "add", "under", "--position=" + ",".join(f"{x:.2f}" for x in start),
                       "--velocity=" + ",".join(f"{x:.2f}" for x in vel))
    assert r.returncode == 0, r.stdout + r.stderr
    for v in offsets:      # each agent's path starts when its reply says (vehicle time)
        swarm.wait_log(v, r"obstacle under added at", 20.0, offsets[v])
    t0 = {v: obstacle_t0_s(swarm.agent_log(v)[offsets[v]:], "under") for v in offsets}
    time.sleep(10.0)       # 40 m at 12 m/s, and past
    closest, t_close = math.inf, None
    for v in offsets:
        samples = swarm.truth.since(v, t_wall)
        d, tb = closest_approach(samples, t0[v], start, vel)
        if d < closest:     # the wall time of that sample: the closest approach
            closest, t_close = d, next(s.t_wall_s for s in samples if s.t_boot_s == tb)
    time.sleep(max(0.0, t_close + watch_s - time.time()))
    swarm.operator("obstacle", "remove", "under")
    during = {v: swarm.truth.since(v, t_wall) for v in offsets}
    late_out = [s.t_wall_s for v in during for s in during[v] if s.t_wall_s >= t_close
                and not band_m[0] <= s.rel_alt_m <= band_m[1]]
    out.update({"top": top, "before_m": before, "closest_m": closest,
                "highest_m": {v: max(s.rel_alt_m for s in during[v]) for v in during},
                "lowest_m": {v: min(s.rel_alt_m for s in during[v]) for v in during},
                "back_in_band_s": (max(late_out) - t_close) if late_out else 0.0,
                "watched_s": time.time() - t_close})
    wait_formation(swarm, 1.5, 90.0)


def fly_wind(swarm: Swarm, rec: WindRecord) -> WindRecord:
    """Formation, 60 s at rest, an upward escape under the fence, a goto, stop: in the
    wind the autopilot's simulator blows."""
    def formation(sw, r):
        r.formation_pairs_m = wait_formation(sw, 0.5, 240.0, hold_s=3.0, speed_mps=0.5)
    return fly_steps(swarm, rec, [("formation", formation), ("drift", _rest_drift),
                                  ("ceiling", _escape_under_ceiling), ("goto", _goto),
                                  ("stop", _stop)])
