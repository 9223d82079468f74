# A mixed fleet: three long-range vehicles (Delta_i = 50 m, the geometry's default) and two
# smaller short-range ones (Delta_i = 35 m, their own airframe). A pair links within Delta_ij = min(Delta_i, Delta_j):
# the long-range triangle 1-2-3 holds links of 44-45 m that only its own radios carry, and
# each short-range vehicle hangs off one long-range vehicle at 28 m (Delta_ij = 35 m).
# An obstacle crosses between 1 and 4 and pushes them apart: the attractive potential (37)
# and the safety layer's connectivity barrier of that pair sit at its own 35 m, so the
# link holds (with one Delta of 50 m for every pair, the pair is pushed past 35 m and
# the two radios no longer hear each other).
#   swarmctl sim configs/mixed-fleet.yaml --out out/mixed-fleet --check
schema: swarmctl.config/1
swarm: {name: mixed}
geometry:
  comm_radius_m: 50.0            # Delta_i of every vehicle without its own comm_radius_m
  min_separation_m: 5.0          # delta_ij
  obstacle_min_separation_m: 5.0 # delta^o_ik
  obstacle_active_m: 30.0        # d^o_ik (< every Delta_i)
  eps_m: 0.1
formation:
  desired_m: 42.0                # d_ij of the long-range pairs
  pairs:                         # every pair with a short-range vehicle: d_ij < Delta_ij - eps
    "1-4": 28.0
    "2-5": 28.0
    "1-5": 30.0
    "2-4": 30.0
    "3-4": 30.0
    "3-5": 30.0
    "4-5": 30.0
controller:
  k_a: 1.0
  k_o: 4.0
airframe:                        # the long-range vehicles (the 6-DOF flight gains)
  att_kp: 400.0
  att_kd: 40.0
  motor_tau_s: 0.02
vehicles:
  - {id: 1, start_enu_m: [0.0, 0.0, 0.0]}
  - {id: 2, start_enu_m: [45.0, 0.0, 0.0]}
  - {id: 3, start_enu_m: [22.5, 38.0, 0.0]}
  - {id: 4, start_enu_m: [-20.0, 20.0, 0.0], comm_radius_m: 35.0, airframe: &small
       {mass_kg: 0.35, tilt_max_deg: 30.0, att_kp: 400.0, att_kd: 40.0, motor_tau_s: 0.02}}
  - {id: 5, start_enu_m: [65.0, 20.0, 0.0], comm_radius_m: 35.0, airframe: *small}
obstacles:
  - id: wedge
    path: {type: constant, start_enu_m: [1.4, 15.6, 0.0], velocity_enu_mps: [-0.3, -0.3, 0.0]}
sim: {duration_s: 120.0, dt_s: 0.001, record_hz: 25.0}
