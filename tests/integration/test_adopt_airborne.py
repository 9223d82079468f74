"""An agent started under a vehicle that is already flying adopts it airborne, on each
flavour of the built-in bridge (PX4 over UDP, ArduCopter over TCP), with real
`swarmctl agent` processes, the operator CLI as a process and the bridge's truth.

A first agent takes vehicle 1 off (the operator's `takeoff`) to its start point 10 m
above home; Ctrl-C (SIGINT) ends it, leaving the vehicle in the autopilot's own hold
(PX4 AUTO.LOITER, ArduCopter GUIDED with a position target), where it keeps flying
without a companion. A second agent on the same vehicle must not take it for landed
(it did: `preflight -> landed`, then `land` answered "already landed" and `takeoff`
flew it down to take-off height): it adopts it into its own hold (the agent streams
its attitude setpoints: PX4 OFFBOARD, ArduCopter attitude targets in GUIDED) without a
descent, `takeoff` says it is already airborne and does not bring it down, and
`land` lands and disarms it.

The bridge runs in this process at twice real time (the agents are on its vehicle
clock); every wait is bounded in wall time.
"""
import asyncio
import dataclasses
import json
import os
import re
import signal
import threading
import time

import pytest

from swarmctl import config, ports
from test_agent_process import CFG, REPO, AgentProc

pytestmark = [pytest.mark.integration, pytest.mark.slow]
GROUND_Z = -30.0
START_Z = -20.0                          # the start point: 10 m above home
HOLD_MODE = {"px4": "AUTO.LOITER", "ardupilot": "GUIDED"}
SPEEDUP = 2.0


class BridgeThread:
    """The built-in bridge serving vehicle 1 of the config, in a thread, and its truth
    sampled about every 20 ms of wall time: (wall s, vehicle s, z m, armed, on ground,
    mode)."""

    def __init__(self, cfg, flavour: str):
        from sitl_bridge.bridge import Bridge
        from sitl_bridge.cli import specs_from_config
        self.udp, self.udp_local = ports.free_udp_port(), ports.free_udp_port()
        self.tcp = ports.free_tcp_port()
        specs, opts = specs_from_config(cfg, udp_base=self.udp, udp_local_base=self.udp_local,
                                        tcp_base=self.tcp, udp=flavour == "px4",
                                        tcp=flavour == "ardupilot", ids={1})
        self.bridge = Bridge(specs, (), dataclasses.replace(opts, speedup=SPEEDUP))
        self.samples: list[tuple] = []
        self.lock = threading.Lock()
        self.error = None
        self._up = threading.Event()
        self._loop = self._stop = None
        self._thread = threading.Thread(target=self._main, daemon=True)

    def _main(self):
        async def run():
            self._loop, self._stop = asyncio.get_running_loop(), asyncio.Event()
            async with self.bridge:
                self._up.set()
                while not self._stop.is_set():
                    tr = self.bridge.truth()[1]
                    with self.lock:
                        self.samples.append((time.monotonic(), tr.t_s, float(tr.p_enu_m[2]),
                                             tr.armed, tr.on_ground, tr.mode))
                    await asyncio.sleep(0.02)
        try:
            asyncio.run(run())
        except BaseException as exc:     # reported by the test
            self.error = exc
        finally:
            self._up.set()

    def __enter__(self):
        self._thread.start()
        assert self._up.wait(60) and self.error is None, repr(self.error)
        return self

    def __exit__(self, *exc):
        if self._loop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(20)

    def last(self) -> tuple:
        with self.lock:
            return self.samples[-1]

    def since(self, wall_s: float) -> list:
        with self.lock:
            return [s for s in self.samples if s[0] >= wall_s]

    def wait(self, pred, timeout_s: float, what: str) -> tuple:
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            assert self.error is None, repr(self.error)
            s = self.last()
            if pred(s):
                return s
            time.sleep(0.05)
        raise AssertionError(f"timed out waiting for {what}; last {self.last()}")


def _cli(agent, *args):
    """The operator CLI, with time to find the swarm on a loaded host."""
    return agent.cli(*args, "--timeout", "30")


def _status(agent) -> dict:
    r = _cli(agent, "status", "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(r.stdout.splitlines()[0])


def _interrupt(agent) -> str:
    agent.p.send_signal(signal.SIGINT)
    agent.p.wait(timeout=30)
    return agent.text()


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_an_agent_started_under_a_flying_vehicle_adopts_it_and_lands_it(tmp_path, flavour):
    swarm = f"adopt{flavour[:3]}{os.getpid()}"
    common = ["--set", "obstacles=[]", "--set", f"swarm.name={swarm}",
              "--set", f"vehicles.0.start_enu_m=[-40.0,-30.0,{START_Z}]",
              "--set", "mission.ready_timeout_s=2",
              *[a for k in range(3) for a in ("--set", f"vehicles.{k}.flavour={flavour}")]]
    cfg = config.load(REPO / CFG, overrides=[common[k + 1] for k in range(0, len(common), 2)])
    with BridgeThread(cfg, flavour) as bt:
        world = {"tcp": bt.tcp} if flavour == "ardupilot" else {"udp": bt.udp}
        world.update(common=common, swarm=swarm)
        (tmp_path / "first").mkdir()
        (tmp_path / "second").mkdir()
        first = AgentProc({**world, "tmp": tmp_path / "first"}, 1)
        second = None
        try:
            first.wait_log("preflight -> landed (preflight_ok)", 90)
            r = _cli(first, "takeoff", "--vehicle", "1")
            assert r.returncode == 0 and "accepted: landed -> arm" in r.stdout, r.stdout + r.stderr
            first.wait_log("takeoff -> ready (at_start)", 90)
            text = _interrupt(first)
            m = re.search(rf"vehicle 1: airborne: position hold \({HOLD_MODE[flavour]}\) at "
                          r"([0-9.]+) m above home$", text.strip().splitlines()[-1])
            assert m and abs(float(m.group(1)) - (START_Z - GROUND_Z)) < 1.0, text[-1500:]
            # without a companion it keeps flying in the autopilot's hold
            left = time.monotonic()
            time.sleep(2.0)
            alone = bt.since(left)
            assert all(armed and not ground and mode == HOLD_MODE[flavour]
                       for _, _, _, armed, ground, mode in alone), alone[-1]
            z_left = alone[0][2]
            assert abs(z_left - START_Z) < 0.5 and max(abs(s[2] - z_left) for s in alone) < 0.3

            second = AgentProc({**world, "tmp": tmp_path / "second"}, 1)
            t_second = time.monotonic()
            second.wait_log("vehicle 1 lifecycle: preflight -> hold (adopt_airborne)", 90)
            text = second.text()
            m = re.search(r"vehicle 1 adopt: adopted an airborne vehicle at ([0-9.]+) m above "
                          rf"home \({HOLD_MODE[flavour]}\): holding with the safety layer on", text)
            assert m and abs(float(m.group(1)) - (z_left - GROUND_Z)) < 0.2, text[-2000:]
            assert "-> landed" not in text and "-> arm" not in text
            second.wait_log("with the safety layer on", 30)       # the agent's hold began
            if flavour == "px4":      # the agent flies it: the attitude mode, its setpoints
                bt.wait(lambda s: s[5] == "OFFBOARD", 30, "OFFBOARD")
            row = _status(second)
            assert row["state"] == "hold" and row["armed"] is True, row
            time.sleep(2.0)
            if flavour == "ardupilot":
                v1 = bt.bridge.vehicle(1)
                assert v1.mode == "GUIDED" and v1.target.t_rx_s > v1.position_target.t_rx_s
            held = bt.since(t_second)
            assert all(armed and not ground for _, _, _, armed, ground, _ in held)
            assert max(abs(s[2] - z_left) for s in held) < 0.5, min(s[2] for s in held)

            # takeoff on an airborne vehicle: said so, nothing flown
            r = _cli(second, "takeoff", "--vehicle", "1")
            assert r.returncode == 0, r.stdout + r.stderr
            assert re.search(r"vehicle 1: takeoff: already airborne \(phase hold, [0-9.]+ m "
                             r"above home; `resume` or a formation command", r.stdout), r.stdout
            t_takeoff = time.monotonic()
            time.sleep(3.0)
            after = bt.since(t_takeoff)
            assert max(abs(s[2] - z_left) for s in after) < 0.5, min(s[2] for s in after)
            assert _status(second)["state"] == "hold"

            r = _cli(second, "land", "--vehicle", "1")
            assert r.returncode == 0 and "accepted: hold -> land" in r.stdout, r.stdout + r.stderr
            landed = bt.wait(lambda s: s[4] and not s[3], 90, "vehicle 1 landed and disarmed")
            assert landed[2] < GROUND_Z + 0.5
            second.wait_log("vehicle 1 lifecycle: land -> landed (disarmed)", 30)
            text = _interrupt(second)
            assert text.strip().splitlines()[-1].endswith(
                "vehicle 1: on the ground, disarmed: nothing to do"), text[-1500:]
        finally:
            first.close()
            if second is not None:
                second.close()
