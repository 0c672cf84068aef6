name: thesis-numerical
description: |
  Thesis numerical experiment (§4.1, Fig. 5.1): 4 point robots, two circular obstacles, goal (-1, -1).
  Values as in the thesis text: c_f=10, c_P=1, c_I=0.9, c_alpha=400, c_zeta=10, R_safe=0.5, 300 s.
robots:
  start: [[5, 10], [5, 12], [2, 10], [2, 12]]
  start_noise_sd: 0.0
  radius: 0.0
formation:
  positions: [[0, 0], [0, 3], [-2, 0], [-2, 3]]
  edges: [[0, 1], [0, 2], [1, 3], [2, 3]]
  weights: 1.0
goal:
  position: [-1, -1]
  tolerance: 0.2
world:
  obstacles:
    - circle: {center: [4, 7], radius: 0.75}
    - circle: {center: [1, 4], radius: 0.75}
controller:
  type: reactive
  gains: {c_f: 10, c_p: 1, c_i: 0.9, c_d: 0, c_alpha: 400, c_zeta: 10}
  safe_distance: 0.5
actuator: {max_speed: 0.7, max_accel: 1.0, deadzone: 0.03, min_speed: 0.1}
sensing:
  mode: ideal
sim: {dt: 0.01, t_max: 300, seed: 0, episodes: 1}
success: {formation_tolerance: 0.1, settle_time: 1.0}
