name: thesis-numerical
description: |
  Thesis numerical experiment (§4.1, Fig. 5.1, Tables 5.1/5.2) as the thesis ran it: 4 point robots, two circles, goal at the origin.
  Gains of §4.1: c_f=10, c_P=1, c_I=0.9, c_alpha=400, c_zeta=10, R_safe=0.5. The centroid goal is
  the origin (eq. 3.5: gamma' = -p_cen; the author's MATLAB file with exactly these gains has goal
  [0; 0]). The numerical robots are limited by a 0.7 m/s cap on the velocity vector only: no
  acceleration limit, deadzone or minimum speed (that is the Gazebo velocity profile of §4.2.2,
  used by the physics experiments). A fixed 300 s horizon without a stall stop, like the thesis'
  MATLAB runs over 0-300 s; Euler steps of 1 ms, at which the success rates no longer depend on the
  step (docs/experiments.md gives the measured dependence). The DWA, which needs an acceleration
  for its dynamic window, gets the Gazebo robots' 1 m/s^2.
robots:
  start: [[5, 10], [5, 12], [2, 10], [2, 12]]
  start_noise_sd: 0.0
  radius: 0.0
formation:
  positions: [[0, 0], [0, 3], [-2, 0], [-2, 3]]
  edges: [[0, 1], [0, 2], [1, 3], [2, 3]]
  weights: 1.0
goal:
  position: [0, 0]
  tolerance: 0.2
world:
  obstacles:
    - circle: {center: [4, 7], radius: 0.75}
    - circle: {center: [1, 4], radius: 0.75}
controller:
  type: reactive
  gains: {c_f: 10, c_p: 1, c_i: 0.9, c_d: 0, c_alpha: 400, c_zeta: 10}
  safe_distance: 0.5
  dwa: {max_accel: 1.0}
actuator: {max_speed: 0.7, max_accel: null, deadzone: 0.0, min_speed: 0.0}
sensing:
  mode: ideal
sim: {dt: 0.001, t_max: 300, seed: 0, episodes: 1, log_every: 100}
success: {formation_tolerance: 0.1, settle_time: 1.0, stall_time: null}
# with backend: mujoco, one physics step per 1 ms step (the default 5 ms would not divide it)
mujoco: {timestep: 0.001}
# as the thesis ran it: the reactive law alone (its straight line is blocked for the formation
# footprint, so the default planning.enabled: auto would plan)
planning: {enabled: false}
