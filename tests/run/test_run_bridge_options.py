"""`swarmctl run`'s in-process bridge: how long a lockstep frame waits for its agents."""
from __future__ import annotations

from pathlib import Path

from swarmctl.run.swarm import LOCKSTEP_GATE_S, RunOptions, bridge_options
from swarmctl.config import loading

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "paper-6dof.yaml"


def test_the_world_waits_for_the_slowest_agent_only_when_every_agent_answers_every_frame():
    """At 50 Hz of control on 50 Hz frames every agent answers every frame, so the
    lockstep world waits up to LOCKSTEP_GATE_S for the last setpoint (a loaded
    100-vehicle process had a third of its frames stepped on stale setpoints with the
    bridge's 0.1 s). At 25 Hz a lockstep run frames every 40 ms (20 physics steps), so
    its agents answer every frame too. At 30 Hz (33.3 ms, no whole number of 2 ms
    physics steps) and in real time the 20 ms frame stays: the agents skip frames by
    design, and a long bound would cost the world a wait on every frame they skip."""
    opts = RunOptions(duration_s=1.0)
    every_frame = loading.load(CONFIG)
    assert every_frame.controller.rate_hz * 0.02 >= 1.0
    fast = bridge_options(every_frame, opts, 0.0)
    assert fast.frame_s == 0.02 and fast.lockstep_timeout_s == LOCKSTEP_GATE_S
    half = loading.load(CONFIG, overrides=["controller.rate_hz=25"])
    slow = bridge_options(half, opts, 0.0)
    assert abs(slow.frame_s - 0.04) < 1e-12 and slow.lockstep_timeout_s == LOCKSTEP_GATE_S
    assert round(slow.frame_s / slow.physics_dt_s) == 20
    odd = bridge_options(loading.load(CONFIG, overrides=["controller.rate_hz=30"]), opts, 0.0)
    assert odd.frame_s == 0.02 and odd.lockstep_timeout_s < LOCKSTEP_GATE_S
    realtime = bridge_options(half, RunOptions(duration_s=1.0, lockstep=False), 0.0)
    assert realtime.frame_s == 0.02 and realtime.lockstep_timeout_s < LOCKSTEP_GATE_S
