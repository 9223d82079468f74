# 25 vehicles on a 5 x 5 grid (rows and columns 30 m apart; the diagonals, 42.4 m, are
# initial edges too, so the grid is held rigid; two cells apart, 60 m, is beyond Delta),
# flown level at 30 m above the ground east then north. No obstacle: one crossing the
# grid meets a vehicle boxed in by 8 linked neighbours (docs/paper-mapping.md item 23).
# 6-DOF model with the actuator limits of configs/paper-6dof.yaml and the safety layer on.
schema: swarmctl.config/1
swarm:
  name: grid25
geometry:
  comm_radius_m: 50.0
  min_separation_m: 5.0
  obstacle_min_separation_m: 5.0
  obstacle_active_m: 15.0
  eps_m: 0.1
formation:
  shape: {type: grid, spacing_m: 30.0}
  plane: horizontal
  altitude_m: 30.0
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
# the grid's slots, each started up to 1 m off its slot and 3 m off its altitude
vehicles:
  - {id: 1, start_enu_m: [-59.7, 60.8, 31.7]}
  - {id: 2, start_enu_m: [-30.5, 59.6, 32.2]}
  - {id: 3, start_enu_m: [-1.0, 60.6, 31.8]}
  - {id: 4, start_enu_m: [29.9, 59.6, 28.7]}
  - {id: 5, start_enu_m: [59.5, 59.9, 30.0]}
  - {id: 6, start_enu_m: [-59.9, 31.0, 31.8]}
  - {id: 7, start_enu_m: [-29.8, 31.0, 28.3]}
  - {id: 8, start_enu_m: [-0.7, 30.2, 27.3]}
  - {id: 9, start_enu_m: [29.1, 30.0, 29.8]}
  - {id: 10, start_enu_m: [60.8, 30.3, 30.1]}
  - {id: 11, start_enu_m: [-60.0, -0.5, 27.1]}
  - {id: 12, start_enu_m: [-30.6, 0.4, 28.2]}
  - {id: 13, start_enu_m: [-0.3, -1.0, 32.0]}
  - {id: 14, start_enu_m: [29.3, -0.5, 32.3]}
  - {id: 15, start_enu_m: [60.0, 0.7, 30.8]}
  - {id: 16, start_enu_m: [-59.5, -30.8, 30.2]}
  - {id: 17, start_enu_m: [-30.0, -29.3, 29.2]}
  - {id: 18, start_enu_m: [0.2, -30.9, 29.3]}
  - {id: 19, start_enu_m: [29.6, -30.7, 31.9]}
  - {id: 20, start_enu_m: [59.8, -29.0, 30.5]}
  - {id: 21, start_enu_m: [-59.8, -59.7, 31.1]}
  - {id: 22, start_enu_m: [-30.7, -60.1, 28.4]}
  - {id: 23, start_enu_m: [-0.2, -60.8, 32.8]}
  - {id: 24, start_enu_m: [29.4, -59.7, 28.8]}
  - {id: 25, start_enu_m: [60.7, -59.7, 27.8]}
mission:
  route:
    waypoints_enu_m: [[300.0, 0.0, 30.0], [300.0, 200.0, 30.0]]
    speed_mps: 5.0
    start_s: 10.0
sim:
  duration_s: 130.0
  dt_s: 0.001
  model: 6dof
  record_hz: 10.0
  ground_z_m: 0.0
