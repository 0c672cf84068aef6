name: dense-plate
description: |
  The dense world carrying a 1 m x 1 m plate through a seeded field of 14 circles (planning on).
  The world, team and gains of dense, unchanged; the payload section is added. dense:
  The 0.8 m square Nexus formation of exp1-exp4 (4 robots, body radius 0.29 m, cycle graph 0-1-2-3-0, same gains).
  The circles are drawn in x = 2 .. 14, y = -4 .. 4 with world.random_obstacles (seed 7), at least
  1 m from the start bodies and the goal; start centroid (0, 0), goal (16, 0). The global planner is on:
  the centroid reference moves at 0.3 m/s along the planned path (200/200 episodes succeed, ideal and lidar;
  with planning.enabled=false the reactive formation splits around a circle almost on the line and
  succeeds in about 88 %).
robots:
  start: [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]]
  start_noise_sd: 0.03
  radius: 0.29
formation:
  positions: [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]]
  edges: [[0, 1], [1, 2], [2, 3], [3, 0]]
goal:
  waypoints: [[0, 0], [16, 0]]
  speed: 0.3
  tolerance: 0.1
world:
  random_obstacles:
    count: 14
    radius: [0.2, 0.4]
    area: [[2, -4], [14, 4]]
    seed: 7
    min_gap: 1.8
    clear_of_start_and_goal: 1.0
controller:
  gains: {c_f: 15, c_p: 0.3, c_i: 0.1, c_alpha: 20, c_zeta: 10}
  safe_distance: 0.3
  robot_safe_distance: 0.2
  fixes: {zeta_leak: 5.0}
actuator: {max_speed: 0.7, max_accel: 1.0, deadzone: 0.03, min_speed: 0.1}
# dense's own plan (margin 0): the plate needs the formation rigid, which the safety filter's edge bound
# (payload.hold_formation, barrier B5) keeps; without it the formation squeezed between circles and the
# plate needed a path 0.3 m farther from them (77.4 s against dense's 58.8 s, docs/transport.md)
planning: {enabled: true}
sim: {t_max: 150}
success: {formation_tolerance: 0.05}
payload:
  # a 1 m x 1 m x 2 cm plate of 5 kg centred on the square: each robot's centre is 0.1 m inside its
  # edge (the footprint margin), the centre of mass 0.4 m inside the support square (docs/transport.md)
  size: [1.0, 1.0, 0.02]
  mass: 5.0
  friction: 0.5
