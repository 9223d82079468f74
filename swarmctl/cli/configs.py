"""The scenario config as every flying command reads it: loaded, validated, and its
mission and airspace (route, altitude band, fence) checked against it once, naming the
file (their checks need the model built from the config, above the config layer)."""
from __future__ import annotations


def load_config(args):
    """``config.load`` of ``args.config`` with ``--case`` and ``--set``, then the mission
    plan's checks (``domain.mission.plan``); raises ConfigError naming the file."""
    from .. import config
    from ..domain.mission import plan
    cfg = config.load(args.config, case=getattr(args, "case", None),
                      overrides=getattr(args, "set", None) or [])
    plan(cfg, str(args.config))
    return cfg


__all__ = ["load_config"]
