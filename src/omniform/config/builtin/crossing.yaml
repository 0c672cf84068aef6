name: crossing
description: |
  Three round obstacles shuttle across the formation's path (moving obstacles; the formation must dodge or wait).
  The 0.8 m square Nexus formation of exp1-exp4 (4 robots, body radius 0.29 m, cycle graph 0-1-2-3-0, same gains).
  Circles of radius 0.3 m at x = 4, 7.5 and 11 move back and forth between y = -3 and y = 3 at
  0.4 m/s, out of phase; start centroid (0, 0), goal (15, 0), reference moving straight at 0.3 m/s.
robots:
  start: [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]]
  start_noise_sd: 0.03
  radius: 0.29
formation:
  positions: [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]]
  edges: [[0, 1], [1, 2], [2, 3], [3, 0]]
goal:
  waypoints: [[0, 0], [15, 0]]
  speed: 0.3
  tolerance: 0.1
world:
  obstacles:
    - circle: {center: [4, 3], radius: 0.3}
      motion: {waypoints: [[4, -3], [4, 3]], speed: 0.4, loop: true}
    - circle: {center: [7.5, -3], radius: 0.3}
      motion: {waypoints: [[7.5, 3], [7.5, -3]], speed: 0.4, loop: true}
    - circle: {center: [11, 0], radius: 0.3}
      motion: {waypoints: [[11, 3], [11, -3], [11, 0]], speed: 0.4, loop: true}
controller:
  gains: {c_f: 15, c_p: 0.3, c_i: 0.1, c_alpha: 20, c_zeta: 10}
  safe_distance: 0.3
  robot_safe_distance: 0.2
  fixes: {zeta_leak: 5.0}
actuator: {max_speed: 0.7, max_accel: 1.0, deadzone: 0.03, min_speed: 0.1}
sim: {t_max: 150}
success: {formation_tolerance: 0.05}
