"""A forged publisher over real Zenoh: its physically impossible states are dropped.

Vehicle 2 publishes a smooth track (x = 2 m/s * t) from its own session; a
third session forges vehicle 2's state 30 m away with a far higher sequence
number, one sample in three. Vehicle 1's bus (plausibility on: 15 m/s top
speed, 2 m margin) drops every forged sample as a jump, keeps hearing the
real track, and counts the drops by reason.
"""
from __future__ import annotations

import asyncio
import time

import pytest

from swarmctl.bus import codec
from swarmctl.bus.codec import VehicleState
from swarmctl.bus.filters import NeighbourParams
from swarmctl.bus.plausibility import IMPLAUSIBLE_JUMP, PlausibilityParams
from swarmctl.bus.neighbours import NeighbourBus
from swarmctl.bus.session import free_tcp_port, local_peer_spec, open_session, state_key

pytestmark = pytest.mark.integration
SWARM = "forge"


def _mesh(n: int):
    ports = [free_tcp_port() for _ in range(n)]
    sessions = [open_session(local_peer_spec(ports[i], ports[:i])) for i in range(n)]
    deadline = time.monotonic() + 10.0
    while any(len(s.info.peers_zid()) < n - 1 for s in sessions):
        assert time.monotonic() < deadline, "peers did not mesh"
        time.sleep(0.01)
    return sessions


def test_forged_jumps_over_zenoh_are_dropped_and_the_real_track_is_kept():
    """Over 1.5 s at 50 Hz: every forged sample (25) reaching vehicle 1 is dropped as an
    implausible jump, none is ever the heard state of vehicle 2 (always within 1 m of
    the real track), and the real samples keep arriving (at least 60 delivered)."""
    sessions = _mesh(3)
    params = NeighbourParams(comm_radius_m=500.0, detection_range_m=100.0, timeout_s=1.0,
                             plausibility=PlausibilityParams(v_max_mps=15.0, margin_m=2.0)
)

    async def body():
        t0 = time.monotonic()
        worst = 0.0
        async with NeighbourBus(sessions[0], SWARM, 1, params) as rx, \
                NeighbourBus(sessions[1], SWARM, 2, params) as real:
            rx.set_own_position((0.0, 0.0, 10.0))
            forger = sessions[2].declare_publisher(state_key(SWARM, 2))
            for k in range(75):
                t = time.monotonic() - t0
                real.publish_own(t, (2.0 * t, 0.0, 10.0), (2.0, 0.0, 0.0))
                if k % 3 == 2:
                    forger.put(codec.encode_vehicle_state(VehicleState(
                        2, 10**6 + k, t, (2.0 * t + 30.0, 0.0, 10.0), (2.0, 0.0, 0.0))))
                await asyncio.sleep(0.02)
                rx.process()
                heard = rx.neighbours().get(2)
                if heard is not None:
                    st = heard.state
                    worst = max(worst, abs(st.position_enu_m[0] - 2.0 * st.t_s))
            await asyncio.sleep(0.1)
            rx.process()
            forger.undeclare()
            return worst, rx.counters
    try:
        worst, counters = asyncio.run(asyncio.wait_for(body(), 20))
    finally:
        for s in sessions:
            s.close()
    assert worst < 1.0
    assert counters.delivered >= 60
    assert counters.dropped[IMPLAUSIBLE_JUMP] >= 20
