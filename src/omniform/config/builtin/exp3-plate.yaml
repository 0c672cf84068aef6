name: exp3-plate
description: |
  Thesis experiment 3 (exp3-corridor) carrying a 1 m x 1 m plate past a 1.8 m corridor entrance.
  The world, team and gains of exp3-corridor, unchanged; the payload section is added. exp3-corridor:
  Four Nexus robots (body radius 0.29 m, 1.38 m wide as a formation), cycle graph 0-1-2-3-0. The
  corridor is two free-standing 3 m walls (0.1 m thick boxes) from x = 4 to 7 at y = +-0.90, so
  inside it the bodies have only 0.21 m on each side; outside there is room to pass. The centroid
  reference moves from (0, 0) to (10, 0) at 0.3 m/s along the global planner's path, which (as in
  the thesis' run) goes around the corridor: inflated by the formation footprint it is closed.
  With planning.enabled=false the reactive formation squeezes through and the DWA stops at the mouth.
robots:
  start: [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]]
  start_noise_sd: 0.03
  radius: 0.29
formation:
  positions: [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]]
  edges: [[0, 1], [1, 2], [2, 3], [3, 0]]
goal:
  waypoints: [[0, 0], [10, 0]]
  speed: 0.3
  tolerance: 0.1
world:
  obstacles:
    - polygon: [[4, 0.90], [7, 0.90], [7, 1.00], [4, 1.00]]
    - polygon: [[4, -1.00], [7, -1.00], [7, -0.90], [4, -0.90]]
controller:
  # gains for the 0.8 m Nexus formation, chosen by measurement over exp2-exp4 together (docs/scenarios.md)
  gains: {c_f: 15, c_p: 0.3, c_i: 0.1, c_alpha: 20, c_zeta: 10}
  safe_distance: 0.3
  robot_safe_distance: 0.2
  fixes: {zeta_leak: 5.0}
planning: {enabled: true}
actuator: {max_speed: 0.7, max_accel: 1.0, deadzone: 0.03, min_speed: 0.1}
sim: {t_max: 120}
success: {formation_tolerance: 0.05}
payload:
  # a 1 m x 1 m x 2 cm plate of 5 kg centred on the square: each robot's centre is 0.1 m inside its
  # edge (the footprint margin), the centre of mass 0.4 m inside the support square (docs/transport.md)
  size: [1.0, 1.0, 0.02]
  mass: 5.0
  friction: 0.5
