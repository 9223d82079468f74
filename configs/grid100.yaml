# 100 vehicles on a 10 x 10 grid (rows and columns 30 m apart, jittered by up to
# 1.5 m; the diagonals, 42.4 m, are initial edges too; two apart, 60 m, is beyond
# Delta), holding that grid (formation.shape: d_ij = slot distances) while two obstacles
# cross it.
# The 6-DOF model and gains of configs/paper-6dof.yaml (actuator limits, safety layer).
# The bus is spatial (the default): each agent hears the cells around it, not the
# whole swarm (docs/bus.md).
#   swarmctl sim configs/grid100.yaml --out out/grid100
# In 60 s of sim: no initial edge lost (342), no pair within delta, no vehicle within
# delta_o of an obstacle; the formation has not settled by then (initial edges up to
# 13 m off d_ij, up to 2.6 m/s at the end), so `--check` reports (4a)/(4b) open.
# Flown through the bridge (`swarmctl run ... --lockstep`) it runs far below real time
# on a 2-core machine (docs/performance.md, "Scale").
schema: swarmctl.config/1
swarm:
  name: grid100
  origin: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
geometry:
  comm_radius_m: 50.0
  min_separation_m: 5.0
  obstacle_min_separation_m: 5.0
  obstacle_active_m: 15.0
  eps_m: 0.1
formation:
  shape: {type: grid, spacing_m: 30.0}
controller:
  alpha1: 1.0
  alpha2: 1.0
  alpha3: 0.1
  alpha4: 0.001
  beta_n: 0.1
  k_r: 1.0
  k_a: 4.0
  k_d: 0.5
  k_o: 1.0
  filter_lambda_s: 0.05
  potential_shape: c1
  inner_band: hold_max
  w_form: fade
  boundary_layer_mps: 0.05
  sliding_reference: filtered
  connectivity_preservation: true
  rate_hz: 50.0
  yaw_enu_rad: 0.0
  saturate: true
airframe:
  mass_kg: 0.5
  inertia_kgm2: [0.003, 0.002, 0.0025]
  drag_nspm: [0.01, 0.01, 0.01]
  att_kp: 400.0
  att_kd: 40.0
  att_law: pd
  motor_tau_s: 0.02
  thrust_max_mg: 2.0
  thrust_min_mg: 0.05
  tilt_max_deg: 35.0
  hover_thrust: 0.5
vehicles:
  - {id: 1, start_enu_m: [-134.0, -134.7, -0.6], flavour: px4}
  - {id: 2, start_enu_m: [-106.4, -133.6, 0.3], flavour: ardupilot}
  - {id: 3, start_enu_m: [-74.1, -133.8, 0.6], flavour: px4}
  - {id: 4, start_enu_m: [-45.9, -133.6, -0.6], flavour: ardupilot}
  - {id: 5, start_enu_m: [-14.6, -134.8, 0.3], flavour: px4}
  - {id: 6, start_enu_m: [15.1, -133.5, 0.0], flavour: ardupilot}
  - {id: 7, start_enu_m: [45.8, -135.0, 1.5], flavour: px4}
  - {id: 8, start_enu_m: [76.4, -135.3, -0.5], flavour: ardupilot}
  - {id: 9, start_enu_m: [106.1, -134.1, 0.6], flavour: px4}
  - {id: 10, start_enu_m: [134.7, -135.3, -1.1], flavour: ardupilot}
  - {id: 11, start_enu_m: [-134.6, -106.3, -0.7], flavour: px4}
  - {id: 12, start_enu_m: [-104.5, -106.5, 1.0], flavour: ardupilot}
  - {id: 13, start_enu_m: [-76.3, -104.9, 0.1], flavour: px4}
  - {id: 14, start_enu_m: [-45.8, -103.6, -0.5], flavour: ardupilot}
  - {id: 15, start_enu_m: [-15.0, -103.9, 0.5], flavour: px4}
  - {id: 16, start_enu_m: [14.7, -106.2, 1.4], flavour: ardupilot}
  - {id: 17, start_enu_m: [45.3, -104.8, 0.3], flavour: px4}
  - {id: 18, start_enu_m: [73.9, -104.8, 0.2], flavour: ardupilot}
  - {id: 19, start_enu_m: [105.2, -105.9, 0.6], flavour: px4}
  - {id: 20, start_enu_m: [133.7, -105.5, -1.2], flavour: ardupilot}
  - {id: 21, start_enu_m: [-134.3, -75.0, -0.1], flavour: px4}
  - {id: 22, start_enu_m: [-106.3, -75.2, -0.8], flavour: ardupilot}
  - {id: 23, start_enu_m: [-75.6, -75.3, 0.6], flavour: px4}
  - {id: 24, start_enu_m: [-44.1, -75.4, 0.5], flavour: ardupilot}
  - {id: 25, start_enu_m: [-15.0, -74.5, -0.5], flavour: px4}
  - {id: 26, start_enu_m: [16.2, -74.5, -0.9], flavour: ardupilot}
  - {id: 27, start_enu_m: [45.2, -74.3, 0.8], flavour: px4}
  - {id: 28, start_enu_m: [74.8, -75.7, 0.3], flavour: ardupilot}
  - {id: 29, start_enu_m: [105.7, -75.0, -0.9], flavour: px4}
  - {id: 30, start_enu_m: [135.3, -74.2, 1.2], flavour: ardupilot}
  - {id: 31, start_enu_m: [-133.5, -45.4, 0.9], flavour: px4}
  - {id: 32, start_enu_m: [-104.4, -43.6, 0.0], flavour: ardupilot}
  - {id: 33, start_enu_m: [-73.9, -45.0, -0.6], flavour: px4}
  - {id: 34, start_enu_m: [-43.6, -45.6, -0.6], flavour: ardupilot}
  - {id: 35, start_enu_m: [-16.3, -46.5, -0.5], flavour: px4}
  - {id: 36, start_enu_m: [14.3, -44.3, -1.5], flavour: ardupilot}
  - {id: 37, start_enu_m: [46.2, -44.1, 1.2], flavour: px4}
  - {id: 38, start_enu_m: [75.8, -44.5, 0.8], flavour: ardupilot}
  - {id: 39, start_enu_m: [106.1, -43.9, -0.7], flavour: px4}
  - {id: 40, start_enu_m: [136.4, -43.5, 0.6], flavour: ardupilot}
  - {id: 41, start_enu_m: [-134.7, -14.7, 0.6], flavour: px4}
  - {id: 42, start_enu_m: [-103.8, -15.6, -0.3], flavour: ardupilot}
  - {id: 43, start_enu_m: [-75.6, -14.3, -1.4], flavour: px4}
  - {id: 44, start_enu_m: [-45.3, -15.3, -0.3], flavour: ardupilot}
  - {id: 45, start_enu_m: [-14.8, -15.8, 1.2], flavour: px4}
  - {id: 46, start_enu_m: [14.6, -13.6, 1.3], flavour: ardupilot}
  - {id: 47, start_enu_m: [44.5, -15.4, 0.4], flavour: px4}
  - {id: 48, start_enu_m: [74.7, -16.2, -0.7], flavour: ardupilot}
  - {id: 49, start_enu_m: [104.1, -15.2, 1.2], flavour: px4}
  - {id: 50, start_enu_m: [134.9, -16.4, 0.8], flavour: ardupilot}
  - {id: 51, start_enu_m: [-133.9, 16.2, -0.2], flavour: px4}
  - {id: 52, start_enu_m: [-105.6, 16.4, -0.4], flavour: ardupilot}
  - {id: 53, start_enu_m: [-74.8, 16.4, 1.1], flavour: px4}
  - {id: 54, start_enu_m: [-43.8, 16.3, 0.6], flavour: ardupilot}
  - {id: 55, start_enu_m: [-15.5, 14.1, 0.7], flavour: px4}
  - {id: 56, start_enu_m: [15.2, 13.8, 1.1], flavour: ardupilot}
  - {id: 57, start_enu_m: [43.8, 16.0, 0.9], flavour: px4}
  - {id: 58, start_enu_m: [76.4, 14.3, -1.4], flavour: ardupilot}
  - {id: 59, start_enu_m: [105.1, 16.3, 1.3], flavour: px4}
  - {id: 60, start_enu_m: [134.6, 14.7, 1.4], flavour: ardupilot}
  - {id: 61, start_enu_m: [-134.0, 46.3, 0.9], flavour: px4}
  - {id: 62, start_enu_m: [-105.0, 43.9, 0.1], flavour: ardupilot}
  - {id: 63, start_enu_m: [-76.2, 45.8, 0.6], flavour: px4}
  - {id: 64, start_enu_m: [-44.8, 44.6, 0.7], flavour: ardupilot}
  - {id: 65, start_enu_m: [-15.2, 44.8, 0.3], flavour: px4}
  - {id: 66, start_enu_m: [15.3, 44.2, 0.7], flavour: ardupilot}
  - {id: 67, start_enu_m: [44.1, 45.9, -0.6], flavour: px4}
  - {id: 68, start_enu_m: [75.0, 45.6, -0.2], flavour: ardupilot}
  - {id: 69, start_enu_m: [105.0, 43.8, 0.8], flavour: px4}
  - {id: 70, start_enu_m: [134.8, 45.2, -0.9], flavour: ardupilot}
  - {id: 71, start_enu_m: [-134.5, 73.7, -1.0], flavour: px4}
  - {id: 72, start_enu_m: [-104.4, 75.6, 0.0], flavour: ardupilot}
  - {id: 73, start_enu_m: [-75.8, 76.4, -1.3], flavour: px4}
  - {id: 74, start_enu_m: [-45.8, 75.9, 0.8], flavour: ardupilot}
  - {id: 75, start_enu_m: [-14.7, 75.1, -0.5], flavour: px4}
  - {id: 76, start_enu_m: [14.0, 75.4, -0.3], flavour: ardupilot}
  - {id: 77, start_enu_m: [45.8, 74.0, -0.3], flavour: px4}
  - {id: 78, start_enu_m: [75.4, 74.8, -1.4], flavour: ardupilot}
  - {id: 79, start_enu_m: [105.1, 73.8, -1.4], flavour: px4}
  - {id: 80, start_enu_m: [134.2, 74.0, 0.7], flavour: ardupilot}
  - {id: 81, start_enu_m: [-134.4, 105.9, 0.9], flavour: px4}
  - {id: 82, start_enu_m: [-103.6, 104.8, 1.1], flavour: ardupilot}
  - {id: 83, start_enu_m: [-74.6, 105.4, -1.0], flavour: px4}
  - {id: 84, start_enu_m: [-43.9, 105.7, 0.3], flavour: ardupilot}
  - {id: 85, start_enu_m: [-15.6, 104.3, 0.6], flavour: px4}
  - {id: 86, start_enu_m: [15.9, 105.9, -1.4], flavour: ardupilot}
  - {id: 87, start_enu_m: [46.2, 105.1, -0.8], flavour: px4}
  - {id: 88, start_enu_m: [75.7, 105.8, 1.3], flavour: ardupilot}
  - {id: 89, start_enu_m: [104.9, 105.3, 1.4], flavour: px4}
  - {id: 90, start_enu_m: [134.8, 103.9, 0.7], flavour: ardupilot}
  - {id: 91, start_enu_m: [-134.0, 135.2, -0.1], flavour: px4}
  - {id: 92, start_enu_m: [-105.8, 136.4, 1.2], flavour: ardupilot}
  - {id: 93, start_enu_m: [-76.4, 133.9, -0.2], flavour: px4}
  - {id: 94, start_enu_m: [-44.7, 135.3, -0.5], flavour: ardupilot}
  - {id: 95, start_enu_m: [-16.0, 133.7, 1.1], flavour: px4}
  - {id: 96, start_enu_m: [15.4, 134.6, 0.9], flavour: ardupilot}
  - {id: 97, start_enu_m: [45.9, 135.0, 0.8], flavour: px4}
  - {id: 98, start_enu_m: [76.0, 134.7, -1.4], flavour: ardupilot}
  - {id: 99, start_enu_m: [105.6, 134.3, -0.9], flavour: px4}
  - {id: 100, start_enu_m: [134.1, 135.2, -1.5], flavour: ardupilot}
obstacles:
  - id: o1
    path: {type: constant, start_enu_m: [-200.0, -50.0, 0.0], velocity_enu_mps: [2.0, 0.0, 0.0]}
  - id: o2
    path: {type: constant, start_enu_m: [40.0, 200.0, 2.0], velocity_enu_mps: [0.0, -2.0, 0.0]}
sim:
  duration_s: 60.0
  dt_s: 0.001
  model: 6dof
  record_hz: 10.0
  ground_z_m: -30.0
