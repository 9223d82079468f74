# Two vehicles 40 m apart; an obstacle passing between them pushes them apart.
# With connectivity preservation (37) the attractive barrier keeps the link;
# with the comparison potential (38) they are pushed beyond Delta and stop
# hearing each other (range-based dropout on the bus).
schema: swarmctl.config/1
swarm: {name: dropout}
geometry:
  comm_radius_m: 50.0
  min_separation_m: 5.0
  obstacle_min_separation_m: 5.0
  obstacle_active_m: 30.0
  eps_m: 0.1
formation: {desired_m: 40.0}
controller:
  potential_shape: c1
  inner_band: hold_max
  saturate: true
  rate_hz: 50.0
  k_o: 4.0
airframe:
  att_kp: 400.0
  att_kd: 40.0
  motor_tau_s: 0.02
vehicles:
  - {id: 1, start_enu_m: [-20.0, 0.0, 0.0]}
  - {id: 2, start_enu_m: [20.0, 0.0, 0.0]}
obstacles:
  - id: wedge
    path: {type: constant, start_enu_m: [0.0, -8.0, 0.0], velocity_enu_mps: [0.0, 0.3, 0.0]}
sim: {duration_s: 60.0, dt_s: 0.001, model: 6dof, record_hz: 25.0, ground_z_m: -30.0}
cases:
  connectivity: {controller.connectivity_preservation: true}
  comparison: {controller.connectivity_preservation: false}
default_case: connectivity
