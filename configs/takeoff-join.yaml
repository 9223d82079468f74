# Three vehicles whose homes stand 8 m apart in a row and whose start points are the
# row reversed, 12 m north: flown straight, the outer two cross the middle one's route
# (all three meet 6 m north of the middle home). The take-off join (vehicles[].home_enu_m)
# gives each its own layer 6 m apart (min_separation_m + mission.takeoff_margin_m) for the
# crossing and descends them onto the start points: no two closer than 5 m on the way.
# Vehicle 2 is an ArduCopter, 1 and 3 are PX4.
schema: swarmctl.config/1
swarm: {name: takeoff}
geometry:
  comm_radius_m: 25.0
  min_separation_m: 5.0
  obstacle_min_separation_m: 3.0
  obstacle_active_m: 10.0
  eps_m: 0.1
formation:
  shape: {type: line, spacing_m: 8.0, heading_deg: 180.0}   # vehicle 1 at the east end
controller:
  potential_shape: c1
  inner_band: hold_max
  saturate: true
  rate_hz: 50.0
airframe:
  att_kp: 400.0
  att_kd: 40.0
  motor_tau_s: 0.02
vehicles:
  - {id: 1, home_enu_m: [0.0, 0.0], start_enu_m: [16.0, 12.0, 5.0]}
  - {id: 2, home_enu_m: [8.0, 0.0], start_enu_m: [8.0, 12.0, 5.0], flavour: ardupilot}
  - {id: 3, home_enu_m: [16.0, 0.0], start_enu_m: [0.0, 12.0, 5.0]}
mission:
  takeoff_margin_m: 1.0
  takeoff_speed_mps: 3.0
  takeoff_climb_mps: 2.0
sim: {duration_s: 10.0, dt_s: 0.001, model: 6dof, record_hz: 25.0, ground_z_m: 0.0}
