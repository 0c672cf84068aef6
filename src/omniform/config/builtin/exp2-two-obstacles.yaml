name: exp2-two-obstacles
description: |
  Thesis experiment 2 (§5.2, Fig. 5.3): the 0.8 m square formation drives around two obstacles to a goal 8 m away.
  Four Nexus robots (body radius 0.29 m), cycle graph 0-1-2-3-0. Two round obstacles (radius 0.3 m,
  like the thesis' cylinders) sit left and right of the straight line from (0, 0) to (8, 0), each
  overlapping the path of one side of the formation, so the formation has to swerve twice. The
  centroid reference moves from (0, 0) straight to (8, 0) at 0.3 m/s.
  Starts are the desired square plus 3 cm Gaussian noise per coordinate.
robots:
  start: [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]]
  start_noise_sd: 0.03
  radius: 0.29
formation:
  positions: [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]]
  edges: [[0, 1], [1, 2], [2, 3], [3, 0]]
goal:
  waypoints: [[0, 0], [8, 0]]
  speed: 0.3
  tolerance: 0.1
world:
  obstacles:
    - circle: {center: [3.0, 1.0], radius: 0.3}
    - circle: {center: [5.5, -1.0], radius: 0.3}
controller:
  # gains for the 0.8 m Nexus formation, chosen by measurement over exp2-exp4 together (docs/scenarios.md)
  gains: {c_f: 15, c_p: 0.3, c_i: 0.1, c_alpha: 20, c_zeta: 10}
  safe_distance: 0.3
  robot_safe_distance: 0.2
  fixes: {zeta_leak: 5.0}
actuator: {max_speed: 0.7, max_accel: 1.0, deadzone: 0.03, min_speed: 0.1}
sim: {t_max: 120}
success: {formation_tolerance: 0.05}
# as the thesis ran it: the reactive law alone (its straight line is blocked for the formation
# footprint, so the default planning.enabled: auto would plan)
planning: {enabled: false}
