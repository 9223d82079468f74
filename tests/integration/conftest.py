import asyncio
import socket

import numpy as np
import pytest

from swarmctl import config
from swarmctl.agent.run import RunOptions, run_swarm


@pytest.fixture
def fly():
    """Fly a config through bridge + agents + Zenoh + MAVLink in lockstep (bounded)."""
    def _fly(path, duration_s, overrides=(), case=None, out_dir=None, max_wall_s=400.0, hooks=None,
             **options):
        cfg = config.load(path, case=case, overrides=list(overrides))
        opts = RunOptions(duration_s=duration_s, out_dir=out_dir, max_wall_s=max_wall_s, **options)
        return asyncio.run(run_swarm(cfg, opts, hooks=hooks))
    return _fly


@pytest.fixture(scope="session")
def udp_block():
    """``udp_block(n)``: the first of n consecutive free UDP ports on 127.0.0.1
    (the bridge numbers its vehicles' ports from a base)."""
    def _block(n):
        for _ in range(50):
            base = int(np.random.default_rng().integers(20000, 60000))
            socks = []
            try:
                for k in range(n):
                    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                    socks.append(s)
                    s.bind(("127.0.0.1", base + k))
                return base
            except OSError:
                continue
            finally:
                for s in socks:
                    s.close()
        raise RuntimeError("no free UDP port block")
    return _block
