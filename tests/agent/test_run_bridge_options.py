"""`swarmctl run`'s in-process bridge: how long a lockstep frame waits for its agents."""
from __future__ import annotations

from pathlib import Path

from swarmctl.agent.run import LOCKSTEP_GATE_S, RunOptions, bridge_options
from swarmctl.config import loading

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "paper-6dof.yaml"


def test_the_world_waits_for_the_slowest_agent_only_when_every_agent_answers_every_frame():
    """At 50 Hz of control on 50 Hz frames every agent answers every frame, so the
    lockstep world waits up to LOCKSTEP_GATE_S for the last setpoint (a loaded
    100-vehicle process had a third of its frames stepped on stale setpoints with the
    bridge's 0.1 s). At 25 Hz the agents skip every other frame by design: a long
    bound would cost the world a wait on every second frame, so the short one stays."""
    every_frame = loading.load(CONFIG)
    half = loading.load(CONFIG, overrides=["controller.rate_hz=25"])
    opts = RunOptions(duration_s=1.0)
    assert every_frame.controller.rate_hz * 0.02 >= 1.0
    assert bridge_options(every_frame, opts, 0.0).lockstep_timeout_s == LOCKSTEP_GATE_S
    short = bridge_options(half, opts, 0.0)
    assert short.lockstep_timeout_s < LOCKSTEP_GATE_S and short.frame_s == 0.02
