"""The live page of ``swarmctl monitor``: snapshots of what its ``Monitor`` observes (the
same samples its health lines are stepped on), served over HTTP/SSE."""
from __future__ import annotations

from .server import serve_live
from .snapshot import live_snapshot


class MonitorPage:
    """``snapshot()`` of a ``swarmctl.monitor.service.Monitor`` now."""

    def __init__(self, mon):
        self.mon = mon
        self._points: tuple | None = None       # (reference, its polyline)

    def snapshot(self) -> dict | None:
        mon = self.mon
        t = mon.clock()
        vs, _ = mon.observer.vehicle_samples(t)
        obs = mon.observer.obstacle_samples(t)
        line = mon.core.last
        fresh = line is not None and t - line.t_s <= 2.0 / mon.opts.rate_hz
        if not fresh:
            line = None     # recomputed from the same samples by live_snapshot
        ms = mon.mission_sample(t, vs)
        routes = []
        ref = mon.mission.reference
        if ref is not None and ms is not None:
            if self._points is None or self._points[0] is not ref:
                self._points = (ref, ref.points_enu_m().round(2).tolist())
            routes = [{"id": "reference", "points_enu_m": self._points[1], "loop": ref.loop}]
        return live_snapshot(t_s=t, vehicles=vs, limits=mon.limits, obstacles=obs,
                             details=mon.observer.details(t), line=line,
                             alerts=mon.core.last_alerts if fresh else None,
                             desired_m={**mon.config_desired_m, **mon.observer.desired_m()},
                             routes=routes, mission=None if ms is None else ms.as_dict(),
                             swarm=mon.cfg.swarm.name, source="live")


async def serve_monitor_page(mon) -> None:
    """Serve ``mon``'s live page on ``mon.opts.http`` until cancelled."""
    page = MonitorPage(mon)
    host, port = mon.opts.http

    def ready(server):
        print(f"swarmctl monitor: live page at {server.url}", flush=True)
    await serve_live(page.snapshot, host, port, ready=ready)
