"""A publisher in another OS process (``python -m swarmctl.bus.selftest``),
the subscriber here, over tcp/127.0.0.1."""
from __future__ import annotations

import subprocess
import sys

import pytest

from swarmctl.bus import filters
from swarmctl.bus.filters import NeighbourParams
from swarmctl.bus.neighbours import NeighbourBus
from swarmctl.bus.session import free_tcp_port, local_endpoint, local_peer_spec, open_session

from _bus_helpers import run, until

pytestmark = pytest.mark.integration


def test_state_from_another_process_is_heard_and_range_filtered():
    port = free_tcp_port()
    sess = open_session(local_peer_spec(port))
    procs = []
    try:
        def spawn(vid, pos):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "swarmctl.bus.selftest", "--connect", local_endpoint(port),
                 "--swarm", "xproc", "--id", str(vid), "--count", "200", "--period-s", "0.01",
                 "--position", pos],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))

        spawn(7, "3,4,0")      # 5 m away: heard
        spawn(8, "0,0,25")     # 25 m away: beyond Delta

        async def main():
            async with NeighbourBus(sess, "xproc", 1, NeighbourParams(10.0, 10.0, 2.0)) as bus:
                bus.set_own_position((0.0, 0.0, 0.0))
                await until(lambda: 7 in bus.neighbours()
                            and bus.counters.dropped[filters.OUT_OF_COMM_RANGE] >= 5,
                            timeout_s=20.0)
                assert 8 not in bus.neighbours()
                st = bus.neighbours()[7].state
                assert st.vehicle_id == 7 and st.position_enu_m == (3.0, 4.0, 0.0)
                assert sum(bus.counters.dropped.values()) == \
                    bus.counters.dropped[filters.OUT_OF_COMM_RANGE]

        run(main(), timeout_s=30.0)
        for p in procs:
            out, err = p.communicate(timeout=20)
            assert p.returncode == 0, err
            assert "published 200" in out
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(timeout=5)
        sess.close()
