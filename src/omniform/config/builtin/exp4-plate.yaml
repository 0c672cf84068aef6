name: exp4-plate
description: |
  Thesis experiment 4 (exp4-narrow-corridor) carrying a 1 m x 1 m plate through the 2 m wide corridor.
  The world, team and gains of exp4-narrow-corridor, unchanged; the payload section is added. exp4-narrow-corridor:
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
payload:
  # a 1 m x 1 m x 2 cm plate of 5 kg centred on the square: each robot's centre is 0.1 m inside its
  # edge (the footprint margin), the centre of mass 0.4 m inside the support square (docs/transport.md)
  size: [1.0, 1.0, 0.02]
  mass: 5.0
  friction: 0.5
