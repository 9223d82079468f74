"""``FakeAutopilot``: a test double written with raw pymavlink for the link's tests.

It plays a PX4 or ArduCopter autopilot at the protocol level (HEARTBEAT at 10 Hz from
component 1, streams only what SET_MESSAGE_INTERVAL asked for, COMMAND_ACKs,
PARAM_VALUE encoded per flavour, arming refusals with STATUSTEXT, PX4's "setpoint
stream before OFFBOARD" rule). It runs in a thread of the test's process.
"""
from __future__ import annotations

import os
import socket
import threading
import time

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav

from swarmctl import frames, ports
from swarmctl.link import flavours

ORIGIN = (47.397742, 8.545594, 488.0)
HOME_ENU = np.array([30.0, -20.0, 0.0])  # where the fake vehicle's home is, swarm frame


def free_port(kind=socket.SOCK_DGRAM) -> int:
    return ports.free_port(kind)


class FakeAutopilot(threading.Thread):
    def __init__(self, conn_str, flavour="ardupilot", sysid=1, params=None, arm_refusals=0,
                 gimbal_heartbeat=True, caps=None):
        super().__init__(daemon=True)
        self.conn = mavutil.mavlink_connection(conn_str, source_system=sysid, source_component=1)
        self.flavour = flavours.get_flavour(flavour)
        self.autopilot = self.flavour.autopilot_id
        self.sysid = sysid
        self.params = dict(params or {})      # name -> (value, type)
        self.arm_refusals = arm_refusals
        self.gimbal_heartbeat = gimbal_heartbeat
        self.caps = caps
        self.armed = False
        self.custom_mode = 0
        self.rel_alt_m = 0.0
        self.target_alt_m = None
        self.intervals: dict[int, float] = {}
        self.last_sent: dict[int, float] = {}
        self.rx: list = []
        self.setpoint_times: list[float] = []
        self.heartbeats_on = True
        self.mode_report_delay_s = 0.0    # a new mode shows in HEARTBEATs this much later
        self._pending_mode: tuple[float, int] | None = None
        self.stop = threading.Event()
        self.lock = threading.Lock()

    # helpers
    def send(self, msg):
        self.conn.mav.send(msg)

    def got(self, mtype):
        with self.lock:
            return [m for m in self.rx if m.get_type() == mtype]

    def ack(self, cmd, result):
        self.send(mav.MAVLink_command_ack_message(cmd, result))

    def param_value(self, name):
        v, t = self.params[name]
        wire = flavours.encode_param_value(v, t, self.flavour.param_bytewise)
        self.send(mav.MAVLink_param_value_message(name.encode(), wire, t, len(self.params), 0))

    # loop
    def run(self):
        t_hb = 0.0
        t_phys = time.monotonic()
        while not self.stop.is_set():
            now = time.monotonic()
            if self._pending_mode is not None and now >= self._pending_mode[0]:
                self.custom_mode, self._pending_mode = self._pending_mode[1], None
            if self.heartbeats_on and now - t_hb > 0.1:
                t_hb = now
                base = 1 | (128 if self.armed else 0)
                self.send(mav.MAVLink_heartbeat_message(2, self.autopilot, base, self.custom_mode,
                                                        4 if self.armed else 3, 3))
                if self.gimbal_heartbeat:
                    self.conn.mav.srcComponent = 154
                    self.send(mav.MAVLink_heartbeat_message(26, 8, 0, 0, 4, 3))
                    self.conn.mav.srcComponent = 1
            dt, t_phys = now - t_phys, now
            if self.target_alt_m is not None and self.armed:
                self.rel_alt_m = min(self.target_alt_m, self.rel_alt_m + 10.0 * dt)
            self.streams(now)
            m = self.conn.recv_match(blocking=True, timeout=0.005)
            while m is not None:
                with self.lock:
                    self.rx.append(m)
                self.handle(m)
                m = self.conn.recv_match(blocking=False)
        self.conn.close()

    def streams(self, now):
        for mid, iv in list(self.intervals.items()):
            if now - self.last_sent.get(mid, 0.0) < iv:
                continue
            self.last_sent[mid] = now
            tb = int(now * 1000) & 0xFFFFFFFF
            if mid == 33:
                lat, lon, alt = frames.enu_to_lla(HOME_ENU + [0, 0, self.rel_alt_m], ORIGIN)
                self.send(mav.MAVLink_global_position_int_message(
                    tb, int(lat * 1e7), int(lon * 1e7), int(alt * 1000),
                    int(self.rel_alt_m * 1000), 100, -200, -50, 0))
            elif mid == 31:
                # 10 deg tilt toward north, nose north (NED yaw 0): pitch -10 deg
                q = frames.rot_to_quat(frames.euler_zyx_to_rot(np.radians([0.0, -10.0, 0.0])))
                self.send(mav.MAVLink_attitude_quaternion_message(tb, *q, 0.1, 0.2, 0.3))
            elif mid == 245:
                self.send(mav.MAVLink_extended_sys_state_message(0, 2 if self.rel_alt_m > 0.1 else 1))

    def handle(self, m):
        t = m.get_type()
        if t == "COMMAND_LONG":
            self.command(m)
        elif t == "PARAM_REQUEST_READ":
            if m.param_id in self.params:
                self.param_value(m.param_id)
        elif t == "PARAM_SET":
            if m.param_id in self.params:
                ptype = self.params[m.param_id][1]
                v = flavours.decode_param_value(m.param_value, ptype, self.flavour.param_bytewise)
                self.params[m.param_id] = (v, ptype)
                self.param_value(m.param_id)
        elif t == "SET_ATTITUDE_TARGET":
            self.setpoint_times.append(time.monotonic())

    def command(self, m):
        c = m.command
        if c == 511:
            self.intervals[int(m.param1)] = m.param2 * 1e-6
            self.ack(c, 0)
        elif c == 512:
            self.ack(c, 0 if self.caps is not None else 3)
            if self.caps is not None:
                self.send(mav.MAVLink_autopilot_version_message(self.caps, 0, 0, 0, 0,
                                                                [0] * 8, [0] * 8, [0] * 8, 0, 0, 0))
        elif c == 400:
            if m.param1 == 1 and self.arm_refusals > 0:
                self.arm_refusals -= 1
                self.send(mav.MAVLink_statustext_message(3, b"PreArm: Need Position Estimate"))
                self.ack(c, 4)
            else:
                self.armed = m.param1 == 1
                self.ack(c, 0)
        elif c == 176:
            main, sub = int(m.param2), int(m.param3)
            name = next((n for n, (a, b) in self.flavour.modes.items() if (a, b) == (main, sub)), None)
            if name is None:
                return self.ack(c, 2)
            if name == "OFFBOARD":
                now = time.monotonic()
                recent = [t for t in self.setpoint_times if now - t < 1.2]
                if not recent or now - recent[-1] > 0.5 or recent[-1] - recent[0] < 1.0 or len(recent) < 3:
                    return self.ack(c, 2)   # PX4 rule: setpoints > 2 Hz for > 1 s
            mode = self.flavour.encode_mode(name)[0]
            if self.mode_report_delay_s > 0 and self.custom_mode != mode:
                if self._pending_mode is None or self._pending_mode[1] != mode:
                    self._pending_mode = (time.monotonic() + self.mode_report_delay_s, mode)
            else:
                self.custom_mode = mode
            self.ack(c, 0)
        elif c == 22:
            if not self.armed:
                return self.ack(c, 4)
            if self.flavour.name == "px4":
                self.target_alt_m = m.param7 - (ORIGIN[2] + HOME_ENU[2])
                self.custom_mode = self.flavour.encode_mode("AUTO.TAKEOFF")[0]
            else:
                if self.custom_mode != 4:
                    return self.ack(c, 4)
                self.target_alt_m = m.param7
            self.ack(c, 0)
        elif c == 21:
            self.custom_mode = self.flavour.encode_mode(self.flavour.land_mode)[0]
            self.ack(c, 0)
        else:
            self.ack(c, 3)


AP_PARAMS = {"GUID_OPTIONS": (0, 6), "ATC_ANGLE_BOOST": (1, 2), "MOT_THST_HOVER": (0.39, 9),
             "GUID_TIMEOUT": (3.0, 9)}
PX4_PARAMS = {"MPC_THR_HOVER": (0.5, 9), "COM_OF_LOSS_T": (1.0, 9), "COM_OBL_RC_ACT": (1, 6)}
