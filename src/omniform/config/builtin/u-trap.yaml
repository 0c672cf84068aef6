name: u-trap
description: |
  A concave U-shaped obstacle opens towards the formation right on the straight way to the goal (the planner engages by itself).
  The 0.8 m square Nexus formation of exp1-exp4 (4 robots, body radius 0.29 m, cycle graph 0-1-2-3-0, same gains).
  The U is 3 walls: the back from (7, -2) to (7, 2) and two 3 m arms back to x = 4; start centroid
  (0, 0), goal (11, 0), reference moving straight at 0.3 m/s. A purely reactive controller
  (planning.enabled: false) drives into the U and stalls there; the straight line is blocked, so the
  default planning.enabled: auto plans, and the path goes around an arm.
robots:
  start: [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]]
  start_noise_sd: 0.03
  radius: 0.29
formation:
  positions: [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]]
  edges: [[0, 1], [1, 2], [2, 3], [3, 0]]
goal:
  waypoints: [[0, 0], [11, 0]]
  speed: 0.3
  tolerance: 0.1
world:
  obstacles:
    - segment: {from: [7, -2], to: [7, 2]}
    - segment: {from: [4, 2], to: [7, 2]}
    - segment: {from: [4, -2], to: [7, -2]}
controller:
  gains: {c_f: 15, c_p: 0.3, c_i: 0.1, c_alpha: 20, c_zeta: 10}
  safe_distance: 0.3
  robot_safe_distance: 0.2
  fixes: {zeta_leak: 5.0}
actuator: {max_speed: 0.7, max_accel: 1.0, deadzone: 0.03, min_speed: 0.1}
sim: {t_max: 150}
success: {formation_tolerance: 0.05}
