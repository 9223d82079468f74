"""Which initial neighbours a vehicle has lost, and where it last heard them.

The agent's side of :mod:`swarmctl.control.rejoin`: an initial neighbour is
lost while it is not heard (after it was heard once) or heard beyond the
connectivity barrier R_c (Delta - eps - margin, where (37) no longer holds it);
the pull aims at its last heard position. Pure bookkeeping, no I/O.
"""
from __future__ import annotations

import math

import numpy as np


class RejoinTracker:
    def __init__(self, initial_ids, comm_limit_m, enabled: bool = True):
        self.initial_ids = tuple(sorted(initial_ids))
        # one limit, or {id: limit} per neighbour (a mixed fleet: each pair's Delta_ij below)
        self.comm_limit_m = ({int(k): float(x) for k, x in comm_limit_m.items()}
                             if isinstance(comm_limit_m, dict) else float(comm_limit_m))
        self.enabled = enabled
        self.last_heard_enu_m: dict[int, tuple] = {}
        self.lost_ids: tuple = ()

    def update(self, p_enu_m, heard_p_enu_m: dict) -> tuple[tuple, np.ndarray]:
        """(lost ids, their last heard positions (K,3)) given what is heard now
        (``{id: p_enu_m}``); remembers every initial neighbour's latest position."""
        lost, where = [], []
        p = tuple(float(x) for x in p_enu_m)
        for vid in self.initial_ids:
            q = heard_p_enu_m.get(vid)
            if q is not None:
                q = tuple(float(x) for x in q)
                self.last_heard_enu_m[vid] = q
                lim = (self.comm_limit_m[vid] if isinstance(self.comm_limit_m, dict)
                       else self.comm_limit_m)
                if math.dist(q, p) < lim:
                    continue
            elif vid not in self.last_heard_enu_m:
                continue                       # never heard: nowhere to fly to
            lost.append(vid)
            where.append(self.last_heard_enu_m[vid])
        if not self.enabled:
            lost, where = [], []
        self.lost_ids = tuple(lost)
        return self.lost_ids, np.array(where, float).reshape(-1, 3)
