"""One emulated autopilot: protocol dispatch and the flight state machine.

State that a real autopilot keeps (armed, mode, setpoint stream, failsafes,
land detector, auto-disarm) lives here; the mode *behaviour* is the
flavour's, the maths is ``autopilot_control``'s, the physics the bridge's.
Bad input is dropped and counted (``drops``), never raised.
"""
from __future__ import annotations

import logging
import math
from collections import Counter
from dataclasses import dataclass


from sitl_bridge import autopilot_control as ac
from sitl_bridge import commands, missions, packets, position_targets, signing
from sitl_bridge.flavours import Flavour
from sitl_bridge.params import ParamStore
from sitl_bridge.spec import VehicleSpec

log = logging.getLogger("sitl_bridge.vehicle")
NO_LIFT_FRACTION = 0.3           # of the weight: "no thrust" for the land detector
STATUSTEXT_REPEAT_S = 1.0
SEV_CRITICAL, SEV_WARNING, SEV_NOTICE, SEV_INFO = 2, 4, 5, 6


@dataclass(frozen=True)
class AttitudeTarget:
    q_ned_frd: tuple     # unit, wxyz, LOCAL_NED -> BODY_FRD
    throttle: float      # normalized 0..1
    type_mask: int
    t_rx_s: float


class Vehicle:
    def __init__(self, spec: VehicleSpec, index: int, flavour: Flavour, bridge):
        self.spec, self.id, self.index, self.flavour, self.bridge = spec, spec.id, index, flavour, bridge
        self.sysid = spec.mavlink_sysid     # on the wire; ``id`` is the swarm id (truth, stats)
        self.params = ParamStore(flavour.param_defs(self.sysid), flavour.param_encoding, spec.params)
        self.demand: ac.DemandArrays = bridge.demand
        self.armed = False
        self.mode = flavour.boot_mode
        self.mode_since_s = 0.0
        self.in_failsafe = False
        self.guided_timed_out = False
        self.target: AttitudeTarget | None = None
        self.position_target: position_targets.PositionTarget | None = None
        self.last_setpoint_s = -math.inf
        self.setpoints_since_frame = 0
        self.home_enu_m = bridge.home_enu_m[index]
        p0 = bridge.start_enu_m[index].copy()
        self.p_enu_m = p0
        self.yaw_enu_rad = spec.start_yaw_enu_rad
        self.hold_p_enu_m = p0.copy()
        self.hold_yaw_enu_rad = spec.start_yaw_enu_rad
        self.takeoff_z_enu_m: float | None = None
        self.landed = True
        self.has_flown = False
        self.no_lift_since_s: float | None = None
        self.links: list = []
        self.signing_key: bytes | None = spec.signing_key   # MAVLink 2 signing (signing.py)
        self.drops: Counter = Counter()
        self.ignored: Counter = Counter()
        self.rx_msgs = 0
        self.tx_msgs_closed_links = 0
        self._reported_drops = 0
        self._last_text_s: dict[str, float] = {}
        self._ready_logged = False

    # --- links ----------------------------------------------------------------
    def add_link(self, link):
        self.links.append(link)
        link.channel.set_signing(signing.link_signing(self, len(self.links) - 1))

    def remove_link(self, link):
        if link in self.links:
            self.links.remove(link)
            self.tx_msgs_closed_links += link.channel.tx_msgs

    @property
    def t_s(self) -> float:
        return self.bridge.t_s

    def drop(self, reason: str, detail: str = "") -> None:
        self.drops[reason] += 1
        if detail:
            log.debug("vehicle %d dropped %s: %s", self.id, reason, detail)

    def statustext(self, severity: int, text: str, key: str | None = None) -> None:
        """STATUSTEXT on every link, at most once per second per ``key``."""
        key = key or text
        last = self._last_text_s.get(key, -math.inf)
        if self.t_s - last < STATUSTEXT_REPEAT_S:
            return
        self._last_text_s[key] = self.t_s
        log.info("vehicle %d: %s", self.id, text)
        msg = packets.statustext(severity, text)
        for link in self.links:
            link.send(msg)

    def broadcast(self, msg) -> None:
        for link in self.links:
            link.send(msg)

    # --- ingress ----------------------------------------------------------------
    def ingest(self, link, data: bytes) -> int:
        """Bytes from one link: parse, budget, dispatch; every failure is a counted drop.

        Returns the number of messages of known type with a valid CRC (the UDP
        link follows a peer only if it speaks MAVLink)."""
        if link.severed:
            return 0
        if link.handled_this_frame >= self.bridge.options.ingress_budget_per_frame:
            self.drop("flood")
            return 0
        msgs, bad = link.channel.decode(data, datagram=link.kind != "tcp")
        if bad:
            self.drops["parse_error"] += bad
        if link.channel.signing is not None:
            for why in link.channel.take_rejected():
                self.drops["signing_" + why] += 1
        for msg in msgs:
            if link.handled_this_frame >= self.bridge.options.ingress_budget_per_frame:
                self.drop("flood")
                continue
            link.handled_this_frame += 1
            self.rx_msgs += 1
            try:
                self.handle(link, msg)
            except Exception as exc:   # a handler bug must not take the bridge down
                self.drop("handler_error", repr(exc))
                log.exception("vehicle %d: handler failed for %s", self.id, msg.get_type())
        link.flush()
        return sum(1 for m in msgs if not m.get_type().startswith("UNKNOWN"))

    def handle(self, link, msg) -> None:
        if msg.get_srcSystem() == self.sysid and msg.get_srcComponent() == 1:
            self.drop("own_sysid")
            return
        handler = _HANDLERS.get(msg.get_msgId())
        if handler is not None:
            handler(self, link, msg)
        elif msg.get_type().startswith("UNKNOWN"):
            self.drop("unknown_message")
        elif msg.get_msgId() not in _SILENT:
            self.ignored[msg.get_type()] += 1   # valid but not implemented: not bad input

    def for_me(self, target_system: int, target_component: int) -> bool:
        return target_system in (0, self.sysid) and target_component in (0, 1)

    def on_attitude_target(self, link, msg) -> None:
        """SET_ATTITUDE_TARGET (#82): range checks, flavour rules, stream tracking."""
        if msg.target_system != self.sysid or msg.target_component not in (0, 1):
            self.drop("wrong_target")
            return
        q, thr = tuple(msg.q), msg.thrust
        q0, q1, q2, q3 = q
        # all finite <=> their sum is: the fields are float32 (no overflow in float64), and
        # a NaN or an infinity (or +inf with -inf) makes the sum non-finite
        total = q0 + q1 + q2 + q3 + thr
        if not (msg.type_mask & 7) == 7:
            total += msg.body_roll_rate + msg.body_pitch_rate + msg.body_yaw_rate
        if not math.isfinite(total):
            self.drop("invalid_field", "non-finite SET_ATTITUDE_TARGET")
            self.statustext(SEV_WARNING, "Rejected attitude target: non-finite field", "nonfinite")
            return
        q_norm = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        if not 0.5 <= q_norm <= 1.5 or not 0.0 <= thr <= 1.0:
            self.drop("invalid_field", f"|q|={q_norm} thrust={thr}")
            self.statustext(SEV_WARNING, "Rejected attitude target: field out of range", "range")
            return
        reason = self.flavour.attitude_target_rule(self, msg, q_norm)
        if reason is not None:
            self.drop("rejected_setpoint", reason)
            self.statustext(SEV_WARNING, "Rejected attitude target: " + reason, "rule")
            return
        t = self.t_s
        self.last_setpoint_s = t
        self.setpoints_since_frame += 1
        self.bridge.on_setpoint()
        q = self.flavour.attitude_target_flown(
            self, (q0 / q_norm, q1 / q_norm, q2 / q_norm, q3 / q_norm))
        self.target = AttitudeTarget(q, float(thr), msg.type_mask, t)
        self.guided_timed_out = False

    def set_position_target(self, target) -> None:
        """An accepted position target replaces a take-off in progress (ArduCopter
        set_destination switches GUIDED to its position sub-mode)."""
        self.position_target = target
        self.takeoff_z_enu_m = None

    def ready(self) -> bool:
        """The emulated EKF has a position (arming possible): ``ready_after_s`` passed."""
        return self.t_s >= self.spec.ready_after_s

    def setpoint_age_s(self) -> float:
        """Vehicle time since the last accepted attitude target (inf: none yet)."""
        return self.t_s - self.last_setpoint_s

    def is_streaming(self) -> bool:
        """A client feeds this vehicle attitude targets (the lockstep gate waits for it):
        one came within ``stream_window_s``, after the last change of what the autopilot
        follows. A client that switched it to hold or land (a mode, or ArduCopter's
        position target) stopped streaming by doing so: it is not waited for."""
        last = self.last_setpoint_s
        if self.t_s - last > self.bridge.options.stream_window_s:
            return False
        pt = self.position_target
        return last > self.mode_since_s and (pt is None or last > pt.t_rx_s)

    # --- state machine ---------------------------------------------------------
    def set_mode(self, mode: str, t_s: float | None = None) -> None:
        if mode == self.mode:
            return
        log.info("vehicle %d: mode %s -> %s", self.id, self.mode, mode)
        self.mode = mode
        self.mode_since_s = self.t_s if t_s is None else t_s
        self.position_target = None
        if mode != "OFFBOARD":
            self.hold_here()
        self.takeoff_z_enu_m = None if mode not in ("AUTO.TAKEOFF",) else self.takeoff_z_enu_m

    def hold_here(self) -> None:
        self.hold_p_enu_m = self.p_enu_m.copy()
        self.hold_yaw_enu_rad = self.yaw_enu_rad

    def failsafe(self, mode: str, text: str) -> None:
        self.in_failsafe = True
        self.set_mode(mode)
        self.statustext(SEV_CRITICAL, text, "failsafe")

    def arm(self) -> None:
        self.armed = True
        self.has_flown = False
        self.no_lift_since_s = None
        self.in_failsafe = False
        self.hold_here()

    def disarm(self, why: str) -> None:
        if self.armed:
            log.info("vehicle %d: disarmed (%s)", self.id, why)
            self.statustext(SEV_INFO, f"Disarmed: {why}", "disarm")
        self.armed = False
        self.takeoff_z_enu_m = None

    def demand_position(self, p_target_enu_m, v_up_mps, v_dn_mps) -> None:
        d, i = self.demand, self.index
        d.kind[i] = ac.POSITION
        d.p_target_enu_m[i] = p_target_enu_m
        d.v_up_max_mps[i] = v_up_mps
        d.v_dn_max_mps[i] = v_dn_mps
        d.yaw_target_enu_rad[i] = self.hold_yaw_enu_rad

    def demand_land(self, speed_mps: float) -> None:
        if self.landed:
            self.demand.kind[self.index] = ac.IDLE
            return
        hp = self.hold_p_enu_m
        self.demand_position((hp[0], hp[1], self.p_enu_m[2] - 100.0), speed_mps, speed_mps)

    def demand_hold(self, v_up_mps: float, v_dn_mps: float) -> None:
        if self.landed:
            self.demand.kind[self.index] = ac.IDLE
        else:
            self.demand_position(self.hold_p_enu_m, v_up_mps, v_dn_mps)

    def update(self, t_s: float, p_enu_m, yaw_enu_rad: float, on_ground: bool) -> None:
        """Once per frame before physics: land detector, failsafes, behaviour."""
        self.p_enu_m, self.yaw_enu_rad, self.landed = p_enu_m, yaw_enu_rad, bool(on_ground)
        if self.armed and not self.landed:
            self.has_flown = True
        if not self._ready_logged and self.ready():
            self._ready_logged = True     # console only: the autopilots say it in their shells
            log.info("vehicle %d: ready to arm (emulated EKF has a position) at t=%.1f s",
                     self.id, t_s)
        d, i = self.demand, self.index
        d.level[i] = False
        d.boost[i] = False
        self.flavour.behaviour(self, t_s)
        self.setpoints_since_frame = 0

    def after_physics(self, t_s: float, thrust_cmd_n: float, weight_n: float) -> None:
        """Auto-disarm: landed with no lifting thrust for the flavour's delay."""
        if not self.armed:
            return
        if self.landed and thrust_cmd_n < NO_LIFT_FRACTION * weight_n:
            if self.no_lift_since_s is None:
                self.no_lift_since_s = t_s
            delay = self.flavour.disarm_delay_s(self)
            if delay >= 0 and t_s - self.no_lift_since_s >= delay:
                self.disarm("landed")
        else:
            self.no_lift_since_s = None

    def report_drops(self) -> None:
        total = sum(self.drops.values())
        if total > self._reported_drops:
            new = total - self._reported_drops
            self._reported_drops = total
            top = ", ".join(f"{k} {v}" for k, v in self.drops.most_common(3))
            log.warning("vehicle %d dropped %d messages (total: %s)", self.id, new, top)
            self.statustext(SEV_NOTICE, f"Dropped {new} bad msgs ({top})"[:50], "drops")


_HANDLERS = {
    82: Vehicle.on_attitude_target,
    **commands.HANDLERS,
    **position_targets.HANDLERS,
    **missions.HANDLERS,
    256: signing.on_setup_signing,
}
_SILENT = {0, 77, 4, 2, 300}   # HEARTBEAT, COMMAND_ACK, PING, SYSTEM_TIME, PROTOCOL_VERSION from peers
