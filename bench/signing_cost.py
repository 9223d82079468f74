"""Benchmark (not a test): what MAVLink 2 signing costs an agent per control step.

Per step an agent sends one SET_ATTITUDE_TARGET and reads (at least) one
GLOBAL_POSITION_INT and one ATTITUDE_QUATERNION. Measured here, best of 5
runs of 20000 each, in microseconds: packing the setpoint unsigned and
signed (``swarmctl.link.signing.Signing`` on pymavlink's encoder), and
checking a received signed frame (signature, stream timestamp).

    python bench/signing_cost.py
"""
from __future__ import annotations

import os
import time

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from swarmctl.link.signing import Signing  # noqa: E402

N, REPEAT = 20000, 5


def best_us(f) -> float:
    best = float("inf")
    for _ in range(REPEAT):
        t = time.perf_counter()
        for _ in range(N):
            f()
        best = min(best, (time.perf_counter() - t) / N)
    return best * 1e6


def main() -> None:
    key = os.urandom(32)
    tx, rx = Signing(key), Signing(key)
    plain, signed = mav.MAVLink(None, 255, 191), mav.MAVLink(None, 255, 191)
    tx.attach(signed)
    sp = mav.MAVLink_set_attitude_target_message(1000, 1, 1, 7, [1.0, 0.0, 0.0, 0.0],
                                                 0.0, 0.0, 0.0, 0.5)

    def pack_signed():
        tx.before_pack(signed)
        return sp.pack(signed)

    ap = mav.MAVLink(None, 1, 1)
    Signing(key).attach(ap)
    gpi = mav.MAVLink_global_position_int_message(1000, 473977420, 85455940, 488000,
                                                  10000, 10, 20, 30, 0)
    frames = iter([gpi.pack(ap) for _ in range(N * REPEAT + 1)])
    unsigned_us = best_us(lambda: sp.pack(plain))
    signed_us = best_us(pack_signed)
    check_us = best_us(lambda: rx.check(next(frames), 33, 1, 1))
    print(f"pack SET_ATTITUDE_TARGET unsigned: {unsigned_us:.1f} us, signed: {signed_us:.1f} us "
          f"(+{signed_us - unsigned_us:.1f}); check a signed frame: {check_us:.1f} us; "
          f"per step (1 sent, 2 received): +{signed_us - unsigned_us + 2 * check_us:.1f} us")


if __name__ == "__main__":
    main()
