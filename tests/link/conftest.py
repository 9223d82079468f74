"""The scripted autopilots of the link's tests, each on a free 127.0.0.1 port."""
import socket

import pytest
from _fake_autopilot import AP_PARAMS, PX4_PARAMS, FakeAutopilot, free_port


@pytest.fixture
def udp_ardupilot():
    port = free_port()
    # the link listens like a GCS on PX4's offboard port; the autopilot sends to it
    ap = FakeAutopilot(f"udpout:127.0.0.1:{port}", "ardupilot", sysid=3, params=AP_PARAMS,
                       arm_refusals=2)
    ap.start()
    yield f"udpin:127.0.0.1:{port}", ap
    ap.stop.set()
    ap.join(2)


@pytest.fixture
def tcp_px4():
    port = free_port(socket.SOCK_STREAM)
    ap = FakeAutopilot(f"tcpin:127.0.0.1:{port}", "px4", sysid=2, params=PX4_PARAMS,
                       caps=16)  # MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    ap.start()
    yield f"tcp:127.0.0.1:{port}", ap
    ap.stop.set()
    ap.join(2)
