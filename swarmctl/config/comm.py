"""Mixed fleets: a communication radius Delta_i per vehicle (``vehicles[].comm_radius_m``,
default ``geometry.comm_radius_m``); a pair hears within Delta_ij = min(Delta_i, Delta_j)
(docs/paper-mapping.md, mixed fleets). The methods :class:`ScenarioCfg` takes from here.
"""
from __future__ import annotations

import numpy as np


class CommRadii:
    """Delta_i / Delta_ij of a ``ScenarioCfg`` (``self.geometry``, ``self.vehicles``)."""

    def _check_comm_radii(self) -> None:
        """Each Delta_i above delta, delta_o and d_o (plus eps), and a bus cell no smaller than
        the largest Delta_i (a neighbour beyond the listened cells would not be heard); a
        ValueError naming the field."""
        geo = self.geometry
        floor_m = max(geo.min_separation_m, geo.obstacle_min_separation_m, geo.obstacle_active_m)
        for k, v in enumerate(self.vehicles):
            if v.comm_radius_m is not None and not v.comm_radius_m > floor_m + geo.eps_m:
                raise ValueError(
                    f"vehicles.{k}.comm_radius_m (vehicle id {v.id}) = {v.comm_radius_m:g} m must be > "
                    f"{floor_m + geo.eps_m:g} m = max(min_separation_m, obstacle_min_separation_m, "
                    f"obstacle_active_m) + eps_m")
        delta = self.comm_max_m
        cell = self.bus.cell_side_m(delta)
        if cell < delta:
            what = ("geometry.comm_radius_m" if delta == geo.comm_radius_m
                    else "the largest vehicles[].comm_radius_m")
            raise ValueError(f"bus: cell_m ({cell:g}) must be >= {what} ({delta:g})")

    def comm_radius_of(self, v) -> float:
        """Delta_i of vehicle ``v`` (its own comm_radius_m, else geometry.comm_radius_m)."""
        return self.geometry.comm_radius_m if v.comm_radius_m is None else v.comm_radius_m

    def comm_radii_m(self) -> np.ndarray:
        """(N,) Delta_i in vehicle order."""
        return np.array([self.comm_radius_of(v) for v in self.vehicles], float)

    def comm_radius_by_id(self) -> dict[int, float]:
        """vehicle id -> Delta_i (the bus's range dropout of a neighbour heard by id)."""
        return {v.id: self.comm_radius_of(v) for v in self.vehicles}

    @property
    def mixed_comm(self) -> bool:
        """True when some Delta_i differs from geometry.comm_radius_m (per-pair Delta_ij)."""
        return any(v.comm_radius_m is not None and v.comm_radius_m != self.geometry.comm_radius_m
                   for v in self.vehicles)

    @property
    def comm_max_m(self) -> float:
        """The largest Delta_i (the candidate pairs and the bus cells must cover it)."""
        return max([self.geometry.comm_radius_m] + [v.comm_radius_m for v in self.vehicles
                                                    if v.comm_radius_m is not None])

    def pair_comm_m(self, pairs_i, pairs_j) -> np.ndarray:
        """Delta_ij = min(Delta_i, Delta_j) of the pairs (vehicle indices)."""
        r = self.comm_radii_m()
        return np.minimum(r[np.asarray(pairs_i, int)], r[np.asarray(pairs_j, int)])
