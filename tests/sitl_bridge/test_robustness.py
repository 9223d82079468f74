"""Bad input never crashes the bridge and never moves a vehicle; every drop is counted."""
import math
import struct

import numpy as np
import pytest

from bridge_helpers import FRAME_S, make_bridge, px4_offboard, run_for
from mavclient import GCS_COMPID, GCS_SYSID, mavlink

NAN, INF = float("nan"), float("inf")


def unknown_frame(rng, msg_id: int) -> bytes:
    """A well-framed MAVLink 2 message with an id no dialect knows (CRC arbitrary)."""
    payload = rng.integers(0, 256, int(rng.integers(1, 40)), dtype=np.uint8).tobytes()
    head = struct.pack("<BBBBBBBHB", 253, len(payload), 0, 0, 0, GCS_SYSID, GCS_COMPID,
                       msg_id & 0xFFFF, msg_id >> 16)
    return head + payload + rng.integers(0, 256, 2, dtype=np.uint8).tobytes()


def fuzz_frames(n: int, target: int, seed: int = 7) -> list[bytes]:
    """``n`` hostile frames; none of them is a valid instruction to vehicle ``target``."""
    rng = np.random.default_rng(seed)
    enc = mavlink.MAVLink(None, GCS_SYSID, GCS_COMPID)
    bad_q = [(NAN, 0, 0, 0), (INF, 0, 0, 0), (0, 0, 0, 0), (3.0, 0, 0, 0), (1, -INF, 0, 0)]
    bad_thrust = [NAN, INF, -INF, -0.2, 1.5, 1e30]
    names = [b"COM_OF_LOSS_T", b"MPC_THR_HOVER", b"COM_OBL_RC_ACT", b"NOT_A_PARAM", b"\xff\xfe"]
    out = []

    def pack(m):
        b = m.pack(enc)
        enc.seq = (enc.seq + 1) & 0xFF
        return b

    for k in range(n):
        kind, j = k % 10, k // 10     # j picks the variant within a kind
        if kind == 0:       # random bytes, often with a MAVLink magic inside
            b = bytearray(rng.integers(0, 256, int(rng.integers(4, 60)), dtype=np.uint8).tobytes())
            b[0] = 253 if j % 2 == 0 else b[0]
            out.append(bytes(b))
        elif kind == 1:     # a setpoint to us with a NaN/inf/out-of-range field
            q = bad_q[j % len(bad_q)] if j % 3 else (1.0, 0, 0, 0)
            thr = bad_thrust[j % len(bad_thrust)] if j % 3 != 1 else 0.9
            if j % 3 == 1 and all(map(math.isfinite, q)) and 0.5 <= np.linalg.norm(q) <= 1.5:
                thr = NAN
            out.append(pack(mavlink.MAVLink_set_attitude_target_message(
                0, target, 1, int(rng.integers(0, 256)) & ~128, q, 0, 0, 0, thr)))
        elif kind == 2:     # a perfectly valid setpoint for someone else
            out.append(pack(mavlink.MAVLink_set_attitude_target_message(
                0, int(rng.integers(2, 256)) if target == 1 else 1, 1, 7, (1, 0, 0, 0), 0, 0, 0, 1.0)))
        elif kind == 3:     # commands for someone else (disarm, land, mode...)
            cmd = [400, 21, 176, 22, 511][j % 5]
            out.append(pack(mavlink.MAVLink_command_long_message(
                int(rng.integers(2, 256)), 1, cmd, 0, 0, 4, 0, 0, 0, 0, 0)))
        elif kind == 4:     # commands to us with NaN / nonsense params or unknown ids
            cmd, p1 = [(400, NAN), (400, 2.5), (176, NAN), (31999, 0.0), (511, NAN)][j % 5]
            out.append(pack(mavlink.MAVLink_command_long_message(
                target, 1, cmd, 0, p1, NAN, 0, 0, 0, 0, NAN)))
        elif kind == 5:     # parameter writes with NaN / inf / out of range / unknown names
            val = [NAN, INF, 1e9, -5.0][j % 4]
            out.append(pack(mavlink.MAVLink_param_set_message(
                target, 1, names[j % len(names)], val, 9)))
        elif kind == 6:     # unknown message ids
            out.append(unknown_frame(rng, int(rng.integers(20000, 2 ** 24))))
        elif kind == 7:     # a valid frame with corrupted CRC or truncated
            good = pack(mavlink.MAVLink_set_attitude_target_message(
                0, target, 1, 7, (1, 0, 0, 0), 0, 0, 0, 1.0))
            b = bytearray(good)
            if j % 2:
                b[-1] ^= 0x5A
                out.append(bytes(b))
            else:
                out.append(bytes(b[: int(rng.integers(3, len(b) - 1))]))
        elif kind == 8:     # flood filler: peers' heartbeats
            out.append(pack(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)))
        else:               # stream requests for someone else, mode messages with bad targets
            out.append(pack(mavlink.MAVLink_set_mode_message(int(rng.integers(2, 256)), 1, 6 << 16)))
    return out


def fly(bridge, c, frames_per_step=None, seconds=4.0):
    """The same valid flight script; ``frames_per_step`` fuzz datagrams sent after each setpoint."""
    px4_offboard(bridge, c, thrust=0.62)
    it = iter(frames_per_step or [])

    def each():
        c.attitude_target(thrust=0.62, q=(0.9990482, 0.0436194, 0.0, 0.0))   # 5 deg roll
        for gram in next(it, ()):
            c.link.to_vehicle(gram)

    run_for(bridge, seconds, each)


def test_fuzz_1e5_frames_changes_nothing_and_the_vehicle_still_flies():
    n_frames = 100_000
    frames = fuzz_frames(n_frames, target=1)
    steps = int(round(4.0 / FRAME_S))
    per_step = -(-n_frames // steps)
    grams = []   # datagrams of 25 frames, per frame step
    for s in range(steps):
        chunk = frames[s * per_step:(s + 1) * per_step]
        grams.append([b"".join(chunk[j:j + 25]) for j in range(0, len(chunk), 25)])

    clean, (cc,) = make_bridge("px4")
    fuzzed, (fc,) = make_bridge("px4")
    object.__setattr__(fuzzed, "options", fuzzed.options.__class__(
        **{**fuzzed.options.__dict__, "drop_report_period_s": 1.0}))
    fly(clean, cc)
    fly(fuzzed, fc, grams)

    a, b = clean.truth()[1], fuzzed.truth()[1]
    for field in ("p_enu_m", "v_enu_mps", "r_enu_flu", "omega_flu_rps"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert b.mode == "OFFBOARD" and b.armed and not b.on_ground and b.p_enu_m[2] > 2.0

    st = fuzzed.stats()["vehicles"][1]
    d = st["dropped"]
    for reason in ("parse_error", "invalid_field", "wrong_target", "unknown_message",
                   "unsupported_command", "unknown_param"):
        assert d.get(reason, 0) > 0, reason
    assert d.get("flood", 0) == 0      # under the per-frame budget: nothing lost to flood control
    assert st["dropped_total"] >= 0.7 * n_frames
    assert clean.stats()["vehicles"][1]["dropped_total"] == 0
    texts = [m.text for m in fc.of_type("STATUSTEXT")]
    assert any(t.startswith("Dropped") for t in texts)
    params = fuzzed.vehicle(1).params
    assert params["COM_OF_LOSS_T"] == 1.0 and params["MPC_THR_HOVER"] == 0.5

    # and it still obeys: a new climb command after the storm is followed
    z0 = fuzzed.truth()[1].p_enu_m[2]
    run_for(fuzzed, 1.0, lambda: fc.attitude_target(thrust=0.8))
    assert fuzzed.truth()[1].p_enu_m[2] > z0 + 0.5


@pytest.mark.parametrize("q, thrust, target, reason", [
    ((NAN, 0, 0, 0), 0.9, 1, "invalid_field"),
    ((1, 0, 0, 0), INF, 1, "invalid_field"),
    ((1, 0, 0, 0), NAN, 1, "invalid_field"),
    ((0, 0, 0, 0), 0.9, 1, "invalid_field"),
    ((1, 0, 0, 0), 1.7, 1, "invalid_field"),
    ((1, 0, 0, 0), 0.9, 9, "wrong_target"),
])
def test_each_bad_setpoint_is_dropped_with_its_reason(q, thrust, target, reason):
    bridge, (c,) = make_bridge("px4")
    px4_offboard(bridge, c, thrust=0.3)          # on the ground, motors below hover
    before = bridge.truth()[1]
    run_for(bridge, 0.5, lambda: c.attitude_target(q=q, thrust=thrust, target=target))
    v = bridge.vehicle(1)
    assert v.drops[reason] == 25
    assert v.target.throttle == pytest.approx(0.3)   # the last good target is still the one used
    after = bridge.truth()[1]
    assert np.allclose(after.p_enu_m, before.p_enu_m) and after.on_ground


def test_flood_is_capped_per_frame_and_counted_then_service_resumes(px4):
    bridge, (c,) = px4
    budget = bridge.options.ingress_budget_per_frame
    hb = c.pack(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    for _ in range(budget + 500):
        c.link.to_vehicle(hb)
    assert bridge.vehicle(1).drops["flood"] == 500
    bridge.step(FRAME_S)
    c.command(512, 148.0)
    bridge.step(FRAME_S)
    assert c.last_ack(512) == 0


def test_random_bytes_over_real_udp_do_not_crash(tmp_path):
    import asyncio
    import socket
    from bridge_helpers import free_port
    from sitl_bridge import Bridge, PortSpec, VehicleSpec

    async def main():
        port = free_port()
        spec = VehicleSpec(id=1, ports=PortSpec(("127.0.0.1", port), ("127.0.0.1", 0), None))
        async with Bridge([spec], speedup=4.0) as bridge:
            addr = bridge.ports(1)["udp_local"]
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            rng = np.random.default_rng(3)
            for _ in range(2000):
                s.sendto(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8).tobytes(),
                         addr)
            s.sendto(b"", addr)
            await asyncio.sleep(0.5)
            s.close()
            return bridge.stats(), bridge.ports(1)["udp_remote"], port

    st, remote, port = asyncio.run(main())
    assert st["vehicles"][1]["dropped"]["parse_error"] > 0 and st["frames"] > 10
    assert remote == ("127.0.0.1", port)     # garbage does not redirect the telemetry
