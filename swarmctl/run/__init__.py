"""`swarmctl run`: the embedded default in one ground process (swarm.py: the SITL bridge,
a Zenoh hub, one agent per vehicle, the monitor and the live page; recorder.py: what it
records)."""
