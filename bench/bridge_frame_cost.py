"""The bridge's CPU per frame at N vehicles, alone (a benchmark, not a test).

One ``Bridge`` in this process, N PX4-flavoured vehicles on in-process memory
links (no sockets: what is left is the bridge's own work), stepped as a lockstep
bridge is: each frame every vehicle gets one SET_ATTITUDE_TARGET (pre-packed, as
an agent sends it), the frame runs (state machines, autopilot controllers, 10
physics steps of the rigid body, telemetry at the PX4 default rates, ~158 msg/s per
vehicle), the telemetry is drained. After arming and OFFBOARD and a warm-up, the
wall time of ``--frames`` frames is measured; reported per N: ms per 20 ms frame,
us per vehicle-frame and the bridge-alone real-time factor (20 ms / frame time).

``--profile`` prints the cProfile top of one measured run. ``--baseline PATH``
also runs every case in a subprocess with PATH first on sys.path (an exported
older tree: ``git archive REV sitl_bridge swarmctl | tar -x -C ../bridge-base``)
and prints both side by side, interleaved. Usage::

    python bench/bridge_frame_cost.py --vehicles 30 100 --frames 500 [--baseline ../bridge-base]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def measure(n: int, frames: int, profile: bool = False) -> dict:
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink.dialects.v20 import common as mavlink

    from sitl_bridge import Bridge, PortSpec, VehicleSpec

    specs = [VehicleSpec(id=i + 1, flavour="px4", home_enu_m=(5.0 * i, 0.0, 0.0),
                         ready_after_s=0.2, ports=PortSpec(None, None, None)) for i in range(n)]
    bridge = Bridge(specs, lockstep=True)
    links = [bridge.attach_memory_link(s.id) for s in specs]
    enc = mavlink.MAVLink(None, 245, 190)

    def pack(msg):
        b = msg.pack(enc)
        enc.seq = (enc.seq + 1) & 0xFF
        return b

    def setpoints():
        return [pack(mavlink.MAVLink_set_attitude_target_message(
            0, i + 1, 1, 7, (1.0, 0.0, 0.0, 0.0), 0, 0, 0, 0.55)) for i in range(n)]

    def frame(sp):
        for link, b in zip(links, sp):
            link.to_vehicle(b)
        bridge.step()
        out = 0
        for link in links:
            out += len(link.drain())
        return out

    sp = setpoints()
    for _ in range(15):                       # 0.3 s: the estimator is ready
        frame(sp)
    for i, link in enumerate(links):
        link.to_vehicle(pack(mavlink.MAVLink_command_long_message(i + 1, 1, 400, 0, 1, 0, 0, 0,
                                                                  0, 0, 0)))
    for _ in range(60):                       # PX4 wants a setpoint stream before OFFBOARD
        frame(sp)
    for i, link in enumerate(links):
        link.to_vehicle(pack(mavlink.MAVLink_command_long_message(i + 1, 1, 176, 0, 1, 6, 0, 0,
                                                                  0, 0, 0)))
    for _ in range(50):                       # warm-up in OFFBOARD
        frame(sp)
    offboard = sum(1 for v in bridge.vehicles if v.mode == "OFFBOARD" and v.armed)
    prof = None
    if profile:
        import cProfile
        prof = cProfile.Profile()
        prof.enable()
    nbytes = 0
    t0 = time.perf_counter()
    for _ in range(frames):
        nbytes += frame(sp)
    wall = time.perf_counter() - t0
    if prof is not None:
        prof.disable()
        import pstats
        pstats.Stats(prof, stream=sys.stderr).sort_stats("tottime").print_stats(25)
    frame_s = bridge.options.frame_s
    ms = 1000 * wall / frames
    return {"vehicles": n, "frames": frames, "ms_per_frame": round(ms, 3),
            "us_per_vehicle_frame": round(1000 * ms / n, 1),
            "bridge_rtf": round(frame_s * frames / wall, 2),
            "bytes_out_per_frame": round(nbytes / frames), "offboard": offboard}


def _in_tree(tree: str, n: int, frames: int) -> dict:
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); sys.path.insert(1, sys.argv[2]);"
            "import bridge_frame_cost as b; print(json.dumps(b.measure(int(sys.argv[3]), "
            "int(sys.argv[4]))))")
    out = subprocess.run([sys.executable, "-c", code, str(Path(tree).resolve()),
                          str(Path(__file__).parent), str(n), str(frames)],
                         capture_output=True, text=True, check=True, cwd=tree)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--vehicles", type=int, nargs="+", default=[30, 100])
    p.add_argument("--frames", type=int, default=500)
    p.add_argument("--repeat", type=int, default=1)
    p.add_argument("--profile", action="store_true")
    p.add_argument("--baseline", help="an older tree to measure side by side")
    args = p.parse_args()
    if args.profile:
        print(json.dumps(measure(args.vehicles[0], args.frames, profile=True)))
        return
    rows = []
    for n in args.vehicles:
        for _ in range(args.repeat):
            if args.baseline:
                rows.append({"code": "baseline", **_in_tree(args.baseline, n, args.frames)})
                print(json.dumps(rows[-1]), flush=True)
            rows.append({"code": "this", **_in_tree(str(ROOT), n, args.frames)})
            print(json.dumps(rows[-1]), flush=True)
    keys = list(rows[0])
    print("\n| " + " | ".join(keys) + " |\n|" + "---|" * len(keys))
    for r in rows:
        print("| " + " | ".join(str(r[k]) for k in keys) + " |")


if __name__ == "__main__":
    main()
