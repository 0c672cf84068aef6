name: gate-plate
description: |
  Six Nexus robots carry a 1.2 m x 2.4 m plate, its long side across the way, through a 2.3 m door: the team turns the plate 90° to pass and turns it back behind the wall.
  Six robots in two columns of three, 0.8 m apart (body radius 0.29 m, Delaunay graph), under a
  1.2 m x 2.4 m x 2 cm plate of 6 kg (mu 0.5), doorway-plate's gains. The wall at x = 5 runs
  from y = 1.15 to 6 and from y = -1.15 to -6; start centroid (0, 0), goal (10, 0), reference
  at 0.3 m/s. Across the way the team is 2.18 m wide over its bodies and the plate 2.4 m: neither
  fits the door, so the planner's footprint disc (1.18 m) would go round the wall; turned 90° the
  team is 1.38 m and the plate 1.2 m wide (planning.squeeze: a payload turns, it never scales).
robots:
  start_centroid: [0, 0]
  start_noise_sd: 0.03
  radius: 0.29
formation:
  positions: [[0.4, -0.8], [0.4, 0.0], [0.4, 0.8], [-0.4, -0.8], [-0.4, 0.0], [-0.4, 0.8]]
  graph: delaunay
goal:
  waypoints: [[0, 0], [10, 0]]
  speed: 0.3
  tolerance: 0.1
world:
  obstacles:
    - segment: {from: [5, 1.15], to: [5, 6]}
    - segment: {from: [5, -1.15], to: [5, -6]}
controller:
  gains: {c_f: 15, c_p: 0.3, c_i: 0.1, c_alpha: 20, c_zeta: 10}
  safe_distance: 0.3
  robot_safe_distance: 0.2
  fixes: {zeta_leak: 5.0}
actuator: {max_speed: 0.7, max_accel: 1.0, deadzone: 0.03, min_speed: 0.1}
payload: {size: [1.2, 2.4, 0.02], mass: 6.0, friction: 0.5}
sim: {t_max: 150}
