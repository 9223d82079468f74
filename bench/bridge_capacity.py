"""How many vehicles one SITL-bridge process serves in real time (a benchmark, not a test).

For each N: a child process runs one ``Bridge`` with N PX4-flavoured vehicles
(UDP only, real time, speedup 1, default streams: ~158 msg/s per vehicle);
this process plays N offboard clients on the other core: a 50 Hz
SET_ATTITUDE_TARGET stream per vehicle, arm + OFFBOARD after 1.5 s, then a
measurement window. Reported per N, over the window:

- real-time factor: vehicle time advanced / wall time (1.00 = keeps up),
- late frames: share of 20 ms frames that started after their slot, max lag,
- bridge CPU: process CPU time / wall time (1.0 = one core saturated),
- telemetry received / nominal, setpoints handled / sent, vehicles in OFFBOARD.

"Serves in real time" = RTF >= 0.99, telemetry >= 95 % of nominal and all
vehicles in OFFBOARD. MAVLink system ids cap one bridge at 250 vehicles;
``--bridges K`` splits the N vehicles over K bridge processes (swarm ids
1..N in consecutive ranges, as ``sitl-bridge --vehicles``; each autopilot's
sysid ``(id - 1) % 250 + 1``, repeating across bridges, each on its own UDP
link); RTF and late frames are then the worst bridge's, bridge CPU the sum.
A late frame is one that started after its 20 ms slot; after a stall the
bridge runs the missed frames back to back, so one stall makes a run of late
frames (max lag tells the stall). Usage::

    python bench/bridge_capacity.py --vehicles 25 50 100 150 200 250 --window 10 --repeat 3
    python bench/bridge_capacity.py --vehicles 500 --bridges 2 4 --window 10
"""
from __future__ import annotations

import argparse
import json
import os
import selectors
import socket
import subprocess
import sys
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

NOMINAL_HZ = {0: 1, 1: 1, 245: 1, 30: 10, 31: 50, 32: 30, 33: 50, 83: 10, 242: 0.5, 49: 0.1,
              74: 4}


# --- child: the bridge --------------------------------------------------------
def sysid_of(vehicle_id: int) -> int:
    return (vehicle_id - 1) % 250 + 1


def serve(n: int, remote_ports: list[int], seconds: float, first_id: int = 1) -> None:
    import asyncio

    from sitl_bridge import Bridge, PortSpec, VehicleSpec

    specs = [VehicleSpec(id=first_id + i, sysid=sysid_of(first_id + i), flavour="px4",
                         home_enu_m=(5.0 * (first_id + i), 0.0, 0.0), ready_after_s=0.5,
                         ports=PortSpec(("127.0.0.1", remote_ports[i]), ("127.0.0.1", 0), None))
             for i in range(n)]

    async def main():
        bridge = Bridge(specs, speedup=1.0)
        overruns = 0
        async with bridge:
            t_end = time.monotonic() + seconds
            while time.monotonic() < t_end:
                await asyncio.sleep(1.0)
                s = bridge.stats()
                bridge.reset_timing_stats()      # overruns/max lag per 1 s interval
                overruns += s["overruns"]
                v = s["vehicles"].values()
                print(json.dumps({
                    "wall": time.monotonic(), "cpu_s": time.process_time(), "t_s": s["t_s"],
                    "frames": s["frames"], "overruns": overruns, "max_lag_s": s["max_lag_s"],
                    "rx": sum(x["rx_msgs"] for x in v), "dropped": s["dropped_total"],
                    "offboard": sum(1 for x in v if x["mode"] == "OFFBOARD" and x["armed"])}),
                    flush=True)
            bridge.stop()

    asyncio.run(main())


# --- parent: N clients ----------------------------------------------------------
def count_messages(data: bytes, counts: dict) -> None:
    i, n = 0, len(data)
    while i + 10 <= n and data[i] == 253:
        mid = data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16)
        counts[mid] = counts.get(mid, 0) + 1
        i += data[i + 1] + 12 + (13 if data[i + 2] & 1 else 0)


def run_one(n: int, window_s: float, warmup_s: float = 3.0, bridges: int = 1) -> dict:
    socks = []
    for _ in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
        socks.append(s)
    ports = [s.getsockname()[1] for s in socks]
    total_s = warmup_s + window_s + 3.0 + 2.0 * bridges
    cuts = [round(k * n / bridges) for k in range(bridges + 1)]   # consecutive id ranges
    children = [subprocess.Popen([sys.executable, __file__, "--serve", str(cuts[k + 1] - cuts[k]),
                                  "--first-id", str(cuts[k] + 1), "--seconds", str(total_s),
                                  "--ports", ",".join(map(str, ports[cuts[k]:cuts[k + 1]]))],
                                 stdout=subprocess.PIPE, text=True)
                for k in range(bridges)]
    sel = selectors.DefaultSelector()
    for k, s in enumerate(socks):
        sel.register(s, selectors.EVENT_READ, k)
    addr = [None] * n
    enc = mavlink.MAVLink(None, 245, 190)
    sysid = [sysid_of(i + 1) for i in range(n)]     # each vehicle's own, on its own link
    setpoint = [mavlink.MAVLink_set_attitude_target_message(0, sysid[i], 1, 7, (1, 0, 0, 0), 0, 0,
                                                            0, 0.51).pack(enc) for i in range(n)]
    arm = [mavlink.MAVLink_command_long_message(sysid[i], 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(enc)
           for i in range(n)]
    offb = [mavlink.MAVLink_command_long_message(sysid[i], 1, 176, 0, 1, 6, 0, 0, 0, 0, 0).pack(enc)
            for i in range(n)]
    counts: dict = {}
    sent = 0
    t_start = time.monotonic()
    deadline = t_start + 120     # N vehicles per child to build and bind on a busy machine
    while None in addr and time.monotonic() < deadline:   # learn each vehicle's address
        for key, _ in sel.select(0.1):
            data, a = key.fileobj.recvfrom(65536)
            addr[key.data] = a
    if None in addr:
        for child in children:
            child.kill()
        raise RuntimeError(f"only {n - addr.count(None)}/{n} vehicles heard from")
    t0 = time.monotonic()
    next_sp = t0
    armed = 0.0
    win_start = t0 + warmup_s
    win_end = win_start + window_s
    in_window = False
    while True:
        now = time.monotonic()
        if now >= win_end:
            break
        if not in_window and now >= win_start:
            in_window, counts, sent = True, {}, 0
        if now >= next_sp:
            for i in range(n):
                socks[i].sendto(setpoint[i], addr[i])
            sent += n
            next_sp += 0.02
            if now - t0 > 1.5 and not in_window and now >= armed:
                # arm + OFFBOARD, again every 0.5 s until the window (a slow bridge may not
                # have been ready to arm yet: its vehicle time runs behind the wall)
                for i in range(n):
                    socks[i].sendto(arm[i], addr[i])
                    socks[i].sendto(offb[i], addr[i])
                armed = now + 0.5
        timeout = max(0.0, min(next_sp, win_end) - time.monotonic())
        for key, _ in sel.select(timeout):
            s = key.fileobj
            while True:
                try:
                    data = s.recv(65536)
                except BlockingIOError:
                    break
                if in_window:
                    count_messages(data, counts)
    per_bridge = []
    for child in children:
        lines = []
        out, _ = child.communicate(timeout=total_s + 30)
        for line in out.splitlines():
            try:
                lines.append(json.loads(line))
            except json.JSONDecodeError:
                pass
        per_bridge.append([x for x in lines if win_start <= x["wall"] <= win_end + 0.5])
    for s in socks:
        s.close()
    rows = []
    for inside in per_bridge:
        a, b = inside[0], inside[-1]
        wall = b["wall"] - a["wall"]
        rows.append({"wall": wall, "rtf": (b["t_s"] - a["t_s"]) / wall,
                     "late": (b["overruns"] - a["overruns"]) / max(1, b["frames"] - a["frames"]),
                     "lag": max(x["max_lag_s"] for x in inside[1:]),
                     "cpu": (b["cpu_s"] - a["cpu_s"]) / wall, "rx": b["rx"] - a["rx"],
                     "offboard": b["offboard"], "dropped": b["dropped"]})
    wall = min(r["wall"] for r in rows)
    nominal = sum(NOMINAL_HZ.values()) * n * window_s
    got = sum(counts.values())
    return {
        "vehicles": n, "bridges": bridges, "window_s": round(wall, 2),
        "rtf": round(min(r["rtf"] for r in rows), 4),
        "late_frames": round(max(r["late"] for r in rows), 4),
        "max_lag_ms": round(1000 * max(r["lag"] for r in rows), 1),
        "bridge_cpu": round(sum(r["cpu"] for r in rows), 3),
        "telemetry_msgs_per_s": round(got / window_s),
        "telemetry_vs_nominal": round(got / nominal, 3),
        "setpoints_handled_vs_sent": round(sum(r["rx"] for r in rows)
                                           / max(1, sent * wall / window_s), 3),
        "offboard": sum(r["offboard"] for r in rows),
        "dropped": sum(r["dropped"] for r in rows),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--vehicles", type=int, nargs="+", default=[25, 50, 100, 150, 200])
    p.add_argument("--window", type=float, default=10.0)
    p.add_argument("--warmup", type=float, default=3.0,
                   help="wall s before the window (arm + OFFBOARD sent from 1.5 s on)")
    p.add_argument("--repeat", type=int, default=1, help="runs per N (the machine may be shared)")
    p.add_argument("--serve", type=int, help=argparse.SUPPRESS)
    p.add_argument("--seconds", type=float, help=argparse.SUPPRESS)
    p.add_argument("--ports", help=argparse.SUPPRESS)
    p.add_argument("--bridges", type=int, nargs="+", default=[1],
                   help="bridge processes to split the N vehicles over (a run per value)")
    p.add_argument("--first-id", type=int, default=1, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.serve:
        serve(args.serve, [int(x) for x in args.ports.split(",")], args.seconds, args.first_id)
        return
    rows = []
    runs = [(n, k) for n in args.vehicles for k in args.bridges for _ in range(args.repeat)]
    for n, k in runs:
        load = os.getloadavg()[0]
        r = run_one(n, args.window, args.warmup, bridges=k)
        ok = r["rtf"] >= 0.99 and r["telemetry_vs_nominal"] >= 0.95 and r["offboard"] == n
        r["real_time"] = ok
        r["load_1min_before"] = round(load, 2)
        rows.append(r)
        print(json.dumps(r), flush=True)
    keys = list(rows[0])
    print("\n| " + " | ".join(keys) + " |\n|" + "---|" * len(keys))
    for r in rows:
        print("| " + " | ".join(str(r[k]) for k in keys) + " |")


if __name__ == "__main__":
    main()
