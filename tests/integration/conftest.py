import asyncio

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
