# Section 4 of the paper, exactly where it is specified; every choice where it
# is not is marked "choice" and explained in docs/paper-mapping.md.
schema: swarmctl.config/1
swarm:
  name: paper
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
  potential_shape: printed        # (37) as printed (kink at d_ij); the default is c1
  inner_band: printed             # (6)/(7) as printed (off inside delta + eps); the default is hold_max
  w_form: printed
  boundary_layer_mps: 0.0        # sgn(s) of (12) as printed
  sliding_reference: filtered    # choice: s_i = p_dot_i - h_i (dynamic surface control)
  connectivity_preservation: true
  rate_hz: 1000.0
  yaw_enu_rad: 0.0               # psi_d = 0 (Section 3.3)
  saturate: false                # the paper's point-mass analysis has no actuator limits
  safety: {mode: paper}          # the law of (12) as printed, no barrier layer (docs/paper-mapping.md)
airframe:
  mass_kg: 0.5
  inertia_kgm2: [0.003, 0.002, 0.0025]
  drag_nspm: [0.01, 0.01, 0.01]
  att_kp: 2.0                    # alpha5
  att_kd: 3.5                    # alpha6
  att_law: pd
  motor_tau_s: 0.0
  thrust_max_mg: 10.0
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
  model: point-mass
  record_hz: 50.0
cases:
  connectivity: {controller.connectivity_preservation: true}
  comparison: {controller.connectivity_preservation: false}
default_case: connectivity
