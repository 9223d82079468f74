"""What every test folder shares: a hard bound on a test's wall time."""
import signal

import pytest


class Hung(BaseException):
    """A test ran past its alarm: a BaseException, so no ``except Exception`` or ``except
    TimeoutError`` in the code under test swallows it."""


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
