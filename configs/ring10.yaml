# Ten vehicles in a ring (side 22 m: neighbours 22 m apart, second neighbours 41.9 m, both
# initial edges within Delta = 50 m; third neighbours 57.6 m, beyond Delta) flown level at
# 30 m above the ground along a 1 km route with two turns while two obstacles cross it.
# The full 6-DOF model with the actuator limits of configs/paper-6dof.yaml and the safety
# layer on. What the mission terms add to the paper's law: docs/paper-mapping.md items 22-24.
schema: swarmctl.config/1
swarm:
  name: ring10
geometry:
  comm_radius_m: 50.0            # Delta
  min_separation_m: 5.0          # delta_ij
  obstacle_min_separation_m: 5.0 # delta^o_ik
  obstacle_active_m: 15.0        # d^o_ik
  eps_m: 0.1
formation:
  shape: {type: ring, spacing_m: 22.0}
  plane: horizontal              # one altitude for all, potentials in the horizontal plane
  altitude_m: 30.0               # above sim.ground_z_m
  # the pull of each vehicle to its slot r(t) + c_i (default 0.3): firmer here, the ring
  # keeps its centroid within 3.8 m of r(t) while obstacles push through it (4.4 m at 0.3)
  slot_gain_n_per_m: 0.5
controller:
  potential_shape: c1
  inner_band: hold_max
  w_form: fade
  rate_hz: 50.0
airframe:
  mass_kg: 0.5
  att_kp: 400.0
  att_kd: 40.0
  motor_tau_s: 0.02
  thrust_max_mg: 2.0
  thrust_min_mg: 0.05
  tilt_max_deg: 35.0
# the ring's slots, each started up to 2 m off its altitude and 1 m off its slot
vehicles:
  - {id: 1, start_enu_m: [36.6, 0.0, 32.0]}
  - {id: 2, start_enu_m: [28.8, 21.9, 28.5]}
  - {id: 3, start_enu_m: [11.0, 33.9, 30.5]}
  - {id: 4, start_enu_m: [-11.0, 34.9, 32.0]}
  - {id: 5, start_enu_m: [-28.8, 20.9, 28.5]}
  - {id: 6, start_enu_m: [-35.6, 1.0, 30.5]}
  - {id: 7, start_enu_m: [-28.8, -20.9, 32.0]}
  - {id: 8, start_enu_m: [-12.0, -33.9, 28.5]}
  - {id: 9, start_enu_m: [11.0, -33.9, 30.5]}
  - {id: 10, start_enu_m: [28.8, -21.9, 32.0]}
mission:
  # the centroid from its start (the start positions' centroid, at altitude_m) east 400 m,
  # north 300 m, east 300 m: 1 km of legs, corners rounded within the acceleration limit
  route:
    waypoints_enu_m: [[400.0, 0.0, 30.0], [400.0, 300.0, 30.0], [700.0, 300.0, 30.0]]
    speed_mps: 6.0
    start_s: 10.0
obstacles:
  # crosses the first leg northward through the ring when the centroid is near E = 200 m
  - id: north
    path: {type: constant, start_enu_m: [200.0, -120.0, 30.0], velocity_enu_mps: [0.0, 3.0, 0.0]}
  # crosses the second leg westward through the ring when the centroid is near N = 150 m
  - id: west
    path: {type: constant, start_enu_m: [700.0, 150.0, 30.0], velocity_enu_mps: [-3.0, 0.0, 0.0]}
sim:
  duration_s: 200.0
  dt_s: 0.001
  model: 6dof
  record_hz: 10.0
  ground_z_m: 0.0
