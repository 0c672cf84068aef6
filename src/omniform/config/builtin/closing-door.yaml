name: closing-door
description: |
  A door closes on the straight way to the goal while the formation drives into a U to reach it (the planner takes over when the team stalls).
  The 0.8 m square Nexus formation of exp1-exp4 (4 robots, body radius 0.29 m, cycle graph 0-1-2-3-0, same gains).
  The U of u-trap (arms from x = 4 to 7 at y = ±2) has a 3 m doorway in its back wall at x = 7, so
  the straight line from the start centroid (0, 0) to the goal (11, 0) is free and planning.enabled:
  auto lets the reactive controller run alone. A disc of radius 1.6 m rolls up from (7, -4) at
  0.4 m/s and stops in the doorway at t = 10 s, before the formation gets there: the team stalls in
  front of it, and after planning.takeover (10 s) without progress the planner hands it a path out
  of the U and around an arm, planned on the walls and the disc where it stands.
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
    - segment: {from: [7, 1.5], to: [7, 2]}
    - segment: {from: [7, -2], to: [7, -1.5]}
    - segment: {from: [4, 2], to: [7, 2]}
    - segment: {from: [4, -2], to: [7, -2]}
    - circle: {center: [7, -4], radius: 1.6}
      motion: {waypoints: [[7, 0]], speed: 0.4}
controller:
  gains: {c_f: 15, c_p: 0.3, c_i: 0.1, c_alpha: 20, c_zeta: 10}
  safe_distance: 0.3
  robot_safe_distance: 0.2
  fixes: {zeta_leak: 5.0}
actuator: {max_speed: 0.7, max_accel: 1.0, deadzone: 0.03, min_speed: 0.1}
sim: {t_max: 150}
success: {formation_tolerance: 0.05}
