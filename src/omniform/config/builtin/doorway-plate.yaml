name: doorway-plate
description: |
  The doorway world carrying a 1 m x 1 m plate: the formation squeezes through a 2 m doorway with it.
  The world, team and gains of doorway, unchanged; the payload section is added. doorway:
  The 0.8 m square Nexus formation of exp1-exp4 (4 robots, body radius 0.29 m, cycle graph 0-1-2-3-0, same gains).
  The wall at x = 5 runs from y = -6 to -0.7 and from y = 1.3 to 6, so the doorway spans
  y = -0.7 .. 1.3 and the formation, centred on y = 0, has 0.01 m to spare on its lower side; start
  centroid (0, 0), goal (10, 0), centroid reference moving straight at 0.3 m/s.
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
    - segment: {from: [5, -6], to: [5, -0.7]}
    - segment: {from: [5, 1.3], to: [5, 6]}
controller:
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
