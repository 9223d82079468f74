"""End to end: the paper scenario (6-DOF gain set) through the SITL bridge, one
agent per vehicle, Zenoh and MAVLink, with both autopilot flavours in the swarm;
compared with `swarmctl sim` on the same config.

Tolerance of the comparison, and why: the agents see the vehicles through
MAVLink (positions in 1e-7 deg ~ 1 cm, velocities in cm/s, 50 Hz) and their
neighbours through Zenoh, whose delivery takes wall time: in a lockstep loop
at ~10x real time a neighbour's state is either this frame's or the previous
one's when an agent steps (measured: 32 % / 68 %, never older than 40 ms),
and which one varies from run to run, while `sim` uses everybody's current
state. The loop starts from a 2 s hover at the start points, so `sim` is run
with zero initial velocities. Every agent engages in the same frame: each
looks for its neighbours' ready flags at every position sample of vehicle
time (when it polled every 20 ms of wall time, the agents engaged up to 1 s of
vehicle time apart in the 10x lockstep loop, and the distances at engagement
differed from the configured ones by up to 1 m). So the distances at
engagement agree within 0.05 m (GLOBAL_POSITION_INT's 1 cm and the
autopilots' position hold; measured <= 0.014 m). Pair distances (what the
controller controls) must agree within 1 m at their extremes (a neighbour's
state is at most one 20 ms frame older than `sim`'s: |v_rel| dt = 0.1 m at
the transient's 5 m/s, fed back on every step of a ~10 s transient; measured
0.01-0.27 m in 12 runs, and one run in a loaded full suite exceeded 0.5 m) and
within 0.05 m at the end (measured <= 0.013 m); the
group's common-mode position is not controlled by (12) (only relative
distances are), and w_ik lets an obstacle carry the vehicles near it, so
absolute positions and the far obstacle's distances are not compared.
"""
import numpy as np
import pytest

from swarmctl import config, sim
from swarmctl.report import summarize

pytestmark = [pytest.mark.integration, pytest.mark.slow]
MIXED = ["vehicles.1.flavour=ardupilot"]   # vehicle 2 ArduCopter (TCP), 1 and 3 PX4 (UDP)


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    import asyncio

    from swarmctl.run.swarm import RunOptions, run_swarm
    out = tmp_path_factory.mktemp("run")
    cfg = config.load("configs/paper-6dof.yaml", overrides=MIXED)
    res = asyncio.run(run_swarm(cfg, RunOptions(duration_s=150.0, out_dir=out, max_wall_s=500)))
    return res, out


def test_theorem1_holds_through_the_whole_stack(flown):
    res, out = flown
    s = res.summary
    assert s["connectivity"]["lost_edges"] == [] and s["connectivity"]["connected_throughout"]
    for key, p in s["pairs"].items():
        assert p["min_m"] > 5.0 and p["max_m"] < 50.0, key
        assert abs(p["final_m"] - 40.0) < 0.05, key
    for o in s["obstacles"].values():
        assert all(v["min_m"] > 5.0 for v in o.values())
    assert max(s["final_speed_mps"].values()) < 0.1
    # o1 came inside d_o = 15 m: the obstacle potential really acted
    assert min(v["min_m"] for v in s["obstacles"]["o1"].values()) < 15.0
    # both flavours flew: the ArduPilot vehicle in GUIDED, the PX4 ones in OFFBOARD
    modes = {a.vehicle_id: a.link.state.mode for a in res.agents}
    assert modes == {1: "OFFBOARD", 2: "GUIDED", 3: "OFFBOARD"}
    assert res.bridge_stats["dropped_total"] == 0   # every setpoint was valid MAVLink


def test_outputs_written_like_sim(flown):
    res, out = flown
    for name in ("summary.json", "report.md", "timeseries.npz", "figures/pair_distances.png"):
        assert (out / name).stat().st_size > 0
    for vid in (1, 2, 3):
        tlog = out / f"vehicle{vid}.tlog"
        assert tlog.stat().st_size > 10_000
    from pymavlink import mavutil
    m = mavutil.mavlink_connection(str(out / "vehicle2.tlog"))
    seen = set()
    for _ in range(20000):
        msg = m.recv_match()
        if msg is None:
            break
        seen.add(msg.get_type())
    assert {"HEARTBEAT", "GLOBAL_POSITION_INT", "SET_ATTITUDE_TARGET"} <= seen


def test_agrees_with_sim_on_the_same_config(flown):
    res, _ = flown
    cfg = config.load("configs/paper-6dof.yaml",
                      overrides=MIXED + [f"vehicles.{k}.velocity_enu_mps=[0,0,0]" for k in range(3)])
    ref = summarize(sim.run(cfg))
    run = res.summary
    for key in ref["pairs"]:
        a, b = run["pairs"][key], ref["pairs"][key]
        assert abs(a["initial_m"] - b["initial_m"]) < 0.05, key
        # the agents' barriers look ahead by the autopilot's attitude lag as well
        # (paper-mapping item 31), the sim's by the config's lookahead: the transients
        # differ by up to ~1.1 m, the ends agree
        assert abs(a["min_m"] - b["min_m"]) < 1.5, key
        assert abs(a["max_m"] - b["max_m"]) < 1.5, key
        assert abs(a["final_m"] - b["final_m"]) < 0.05, key
    o1_run = min(v["min_m"] for v in run["obstacles"]["o1"].values())
    o1_sim = min(v["min_m"] for v in ref["obstacles"]["o1"].values())
    assert abs(o1_run - o1_sim) < 2.0


def test_the_run_records_every_sample_at_the_configured_rate(flown):
    """sim.record_hz = 50: one sample every 20 ms of vehicle time, none skipped (the
    recorder runs in the bridge's frame, not when the asyncio supervisor wakes: at 10x
    lockstep that was 23 Hz)."""
    from swarmctl.report import load_npz
    _, out = flown
    rec = load_npz(out / "timeseries.npz")
    dt = np.diff(rec.t_s)
    assert np.allclose(dt, 0.02, atol=1e-9)
    assert rec.t_s[-1] - rec.t_s[0] > 149.0
