"""The scripted autopilots of the link's tests, each on a free 127.0.0.1 port."""
import signal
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


class Hung(BaseException):
    """A test ran past its alarm: a BaseException, so no ``except TimeoutError`` in the
    code under test swallows it."""


@pytest.fixture
def bounded_12s():
    """The test ends within 12 s, also one whose loop stops awaiting (wait_for cannot
    cancel a loop that never yields): a mutant that spins fails instead of hanging."""
    def hung(signum, frame):
        raise Hung("the test hung")
    old = signal.signal(signal.SIGALRM, hung)
    signal.setitimer(signal.ITIMER_REAL, 12.0)
    yield
    signal.setitimer(signal.ITIMER_REAL, 0.0)
    signal.signal(signal.SIGALRM, old)
