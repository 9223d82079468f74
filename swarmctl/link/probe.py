"""Desk check of one autopilot: ``python -m swarmctl.link.probe URL``.

Connects (HEARTBEAT, streams), reads the flavour's setpoint params, runs the
semantics check (read-only unless ``--allow-set``) and prints a few state
snapshots in the swarm frame. Never arms. Exit status 0 = ready for
attitude setpoints, 2 = configuration refused, 1 = link problem.
"""
from __future__ import annotations

import argparse
import asyncio
import sys

import numpy as np

from swarmctl import frames
from swarmctl.link.errors import VehicleConfigError, VehicleLinkError
from swarmctl.link.vehicle import VehicleLink


async def probe(url: str, *, sysid: int | None = None, baud: int = 57600,
                allow_set: bool = False, seconds: float = 2.0, timeout_s: float = 15.0,
                out=sys.stdout) -> int:
    async with VehicleLink(url, sysid=sysid, baud=baud) as v:
        try:
            fl = await v.connect(timeout_s=timeout_s)
        except VehicleLinkError as e:
            print(f"link: {e}", file=out)
            return 1
        print(f"autopilot sysid {v.sysid}: flavour {fl.name}, mode {v.state.mode}, "
              f"armed {v.state.armed}", file=out)
        print(f"streams (msg id: MAV_RESULT): {v.stream_acks}", file=out)
        try:
            sem = await v.check_setpoint_semantics(allow_set=allow_set)
        except VehicleConfigError as e:
            print(f"REFUSED: {e}", file=out)
            return 2
        finally:
            print(f"params: {v.params}", file=out)
        print(f"semantics: hover {sem.hover_thrust:.3f}, angle boost pre-comp {sem.angle_boost}, "
              f"timeout {sem.setpoint_timeout_s}, set {sem.to_set}, notes {list(sem.notes)}",
              file=out)
        for _ in range(max(1, int(seconds / 0.5))):
            await asyncio.sleep(0.5)
            s = v.state
            eul = (None if s.r_enu_flu is None
                   else np.degrees(frames.rot_to_euler_zyx(s.r_enu_flu)).round(1).tolist())
            p = None if s.p_enu_m is None else np.round(s.p_enu_m, 2).tolist()
            print(f"t_boot {s.time_boot_ms} p_enu {p} euler_enu_deg {eul} "
                  f"link_age {s.link_age_s:.2f}s", file=out)
        print(f"channel {v.channel.counters} link {v.counters}", file=out)
        return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("url", help="pymavlink connection string, e.g. udpin:0.0.0.0:14540, "
                    "tcp:127.0.0.1:5760, /dev/ttyUSB0")
    ap.add_argument("--sysid", type=int)
    ap.add_argument("--baud", type=int, default=57600)
    ap.add_argument("--allow-set", action="store_true",
                    help="let the link fix GUID_OPTIONS / ATC_ANGLE_BOOST")
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--timeout", type=float, default=15.0)
    a = ap.parse_args(argv)
    return asyncio.run(probe(a.url, sysid=a.sysid, baud=a.baud, allow_set=a.allow_set,
                             seconds=a.seconds, timeout_s=a.timeout))


if __name__ == "__main__":
    sys.exit(main())
