name: exp4-narrow-corridor
description: |
  Thesis experiment 4 (§5.2, Fig. 5.5): the formation drives through a 2 m wide, 5 m long corridor with obstacles on each side.
  Four Nexus robots (body radius 0.29 m; the formation is 1.38 m wide, 0.31 m from each side when
  centred), cycle graph 0-1-2-3-0. The corridor runs from x = 3 to 8 between two rows of boxes
  (y = +-1 to +-1.6), and a cross wall at x = 3 from y = +-1 to +-6 leaves no way around it. The
  centroid reference moves from (0, 0) straight through to (11, 0) at 0.3 m/s.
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
    - polygon: [[3, 1.0], [5.4, 1.0], [5.4, 1.6], [3, 1.6]]
    - polygon: [[5.6, 1.0], [8, 1.0], [8, 1.6], [5.6, 1.6]]
    - polygon: [[3, -1.6], [5.4, -1.6], [5.4, -1.0], [3, -1.0]]
    - polygon: [[5.6, -1.6], [8, -1.6], [8, -1.0], [5.6, -1.0]]
    - segment: {from: [3, 1.6], to: [3, 6]}
    - segment: {from: [3, -1.6], to: [3, -6]}
controller:
  # gains for the 0.8 m Nexus formation, chosen by measurement over exp2-exp4 together (docs/scenarios.md)
  gains: {c_f: 15, c_p: 0.3, c_i: 0.1, c_alpha: 20, c_zeta: 10}
  safe_distance: 0.3
  robot_safe_distance: 0.2
  fixes: {zeta_leak: 5.0}
actuator: {max_speed: 0.7, max_accel: 1.0, deadzone: 0.03, min_speed: 0.1}
sim: {t_max: 120}
success: {formation_tolerance: 0.05}
