name: exp1-plate
description: |
  Thesis experiment 1 (exp1-square) carrying a 1 m x 1 m plate on the 0.8 m square: the boundary of a 2 m x 2 m square.
  The world, team and gains of exp1-square, unchanged; the payload section is added. exp1-square:
  Four Nexus robots (body radius 0.29 m, the circle around the 0.425 x 0.375 m base), cycle graph
  0-1-2-3-0, so robot 2 is diagonal to robot 0 (distance 1.131 m, as the thesis' agent 3). No
  obstacles; the centroid reference moves through the corner waypoints at 0.2 m/s and ends where it
  started. Thesis robot limits (§4.2.2): 0.03 m/s deadzone, 0.1 m/s minimum, 0.7 m/s, 1 m/s^2.
  Starts are the desired square plus 3 cm Gaussian noise per coordinate ("approximately in formation").
robots:
  start: [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]]
  start_noise_sd: 0.03
  radius: 0.29
formation:
  positions: [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]]
  edges: [[0, 1], [1, 2], [2, 3], [3, 0]]
goal:
  waypoints: [[0, 0], [2, 0], [2, 2], [0, 2], [0, 0]]
  speed: 0.2
  tolerance: 0.1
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
