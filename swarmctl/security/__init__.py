"""Swarm identities and keys (``keys``), what a Zenoh session needs to join a
secured swarm (``bus``) and signed operator commands (``signing``)."""
