# Section 4 of the paper flown on the full 6-DOF model within realistic
# actuator limits (T_max = 2 m g, tilt <= 35 deg, motor lag 20 ms), through a
# 50 Hz position loop as over MAVLink. The printed gains alpha1..alpha4, beta,
# k_r, k_a, k_d are kept; what changes (docs/paper-mapping.md, items 6, 11-13, 16):
# the C1 potential shape, hold-max inside delta + eps, saturation on, w_ik in the
# form the proof needs, an attitude loop as fast as an autopilot's (alpha5 = 400,
# alpha6 = 40: 20 rad/s, critically damped) instead of the printed 1.4 rad/s, and
# the safety layer between (12) and (27) (controller.safety, on by default).
schema: swarmctl.config/1
swarm:
  name: paper6dof
  origin: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
geometry:
  comm_radius_m: 50.0            # Delta
  min_separation_m: 5.0          # delta_ij
  obstacle_min_separation_m: 5.0 # delta^o_ik
  obstacle_active_m: 15.0        # d^o_ik
  eps_m: 0.1                     # choice: epsilon of (6)/(7), "a small constant"
formation:
  desired_m: 40.0                # d_ij
controller:
  alpha1: 1.0
  alpha2: 1.0
  alpha3: 0.1
  alpha4: 0.001
  beta_n: 0.1
  k_r: 1.0
  k_a: 4.0
  k_d: 0.5
  k_o: 1.0                       # P^o reuses P^r (same k_r)
  filter_lambda_s: 0.05          # choice: lambda of (13) is not given
  potential_shape: c1
  inner_band: hold_max
  w_form: fade                   # the printed w_ik, faded out toward d_o (docs/paper-mapping.md, item 18)
  boundary_layer_mps: 0.05       # sgn(s) as s/phi inside 5 cm/s: no chatter at rest (item 20)
  sliding_reference: filtered    # choice: s_i = p_dot_i - h_i (dynamic surface control)
  connectivity_preservation: true
  rate_hz: 50.0
  yaw_enu_rad: 0.0               # psi_d = 0 (Section 3.3)
  saturate: true
airframe:
  mass_kg: 0.5
  inertia_kgm2: [0.003, 0.002, 0.0025]
  drag_nspm: [0.01, 0.01, 0.01]
  att_kp: 400.0                  # alpha5 (printed: 2)
  att_kd: 40.0                   # alpha6 (printed: 3.5)
  att_law: pd
  motor_tau_s: 0.02
  thrust_max_mg: 2.0
  thrust_min_mg: 0.05
  tilt_max_deg: 35.0
  hover_thrust: 0.5
vehicles:
  - {id: 1, start_enu_m: [-40.0, -30.0, 0.0], velocity_enu_mps: [0.0, 0.6, 0.0]}
  - {id: 2, start_enu_m: [-15.0, -40.0, 5.0], velocity_enu_mps: [0.0, 0.4, 0.0]}
  - {id: 3, start_enu_m: [0.0, -40.0, 0.0], velocity_enu_mps: [0.0, 0.1, 0.0]}
obstacles:
  # choice: the printed start positions equal UAV 1 and 2's; see docs/paper-mapping.md
  - id: o1
    path: {type: rotating, start_enu_m: [-70.0, -25.0, 3.0], speed_mps: 2.0, rate_rps: 0.01}
  - id: o2
    path: {type: constant, start_enu_m: [50.0, 20.0, 0.0], velocity_enu_mps: [0.0, -1.0, 0.0]}
sim:
  duration_s: 150.0
  dt_s: 0.001
  model: 6dof
  record_hz: 50.0
  ground_z_m: -30.0               # the formation flies 30 m above ground
cases:
  connectivity: {controller.connectivity_preservation: true}
  comparison: {controller.connectivity_preservation: false}
  # ArduCopter SITL's SIM_WIND_SPD 8, SIM_WIND_DIR 270 (from the west), SIM_WIND_TURB 2 and
  # its multicopter drag on the air-relative velocity, m g / V_t with V_t = 15 m/s
  # (docs/paper-mapping.md item 32); the observer and anchor are on (the 6-DOF default)
  wind:
    sim.wind: {speed_mps: 8.0, from_deg: 270.0, turbulence_mps: 2.0, seed: 1}
    airframe.terminal_velocity_mps: 15.0
  wind-no-observer:
    sim.wind: {speed_mps: 8.0, from_deg: 270.0, turbulence_mps: 2.0, seed: 1}
    airframe.terminal_velocity_mps: 15.0
    controller.disturbance_observer: false
default_case: connectivity
