name: maze
description: |
  A walled 16 m x 8 m maze: two staggered inner walls with 2.5 m openings at opposite ends (the planner engages by itself).
  The 0.8 m square Nexus formation of exp1-exp4 (4 robots, body radius 0.29 m, cycle graph 0-1-2-3-0, same gains).
  Outer walls bound x = -2 .. 14, y = -4 .. 4; an inner wall at x = 4 leaves an opening at the top
  (y = 1.5 .. 4), one at x = 8 an opening at the bottom (y = -4 .. -1.5). Start centroid (0, 0),
  goal (11.5, 0), reference moving straight at 0.3 m/s; the reactive controller alone (planning.enabled: false)
  stalls at the first wall; auto plans (the straight line is blocked).
robots:
  start: [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]]
  start_noise_sd: 0.03
  radius: 0.29
formation:
  positions: [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]]
  edges: [[0, 1], [1, 2], [2, 3], [3, 0]]
goal:
  waypoints: [[0, 0], [11.5, 0]]
  speed: 0.3
  tolerance: 0.1
world:
  obstacles:
    - segment: {from: [-2, -4], to: [14, -4]}
    - segment: {from: [14, -4], to: [14, 4]}
    - segment: {from: [14, 4], to: [-2, 4]}
    - segment: {from: [-2, 4], to: [-2, -4]}
    - segment: {from: [4, -4], to: [4, 1.5]}
    - segment: {from: [8, -1.5], to: [8, 4]}
controller:
  gains: {c_f: 15, c_p: 0.3, c_i: 0.1, c_alpha: 20, c_zeta: 10}
  safe_distance: 0.3
  robot_safe_distance: 0.2
  fixes: {zeta_leak: 5.0}
actuator: {max_speed: 0.7, max_accel: 1.0, deadzone: 0.03, min_speed: 0.1}
sim: {t_max: 200}
success: {formation_tolerance: 0.05}
