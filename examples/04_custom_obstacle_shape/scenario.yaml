# Two turned rectangles (the shape rectangle.py registers) between the formation and its goal.
#     .venv/bin/omniform run examples/04_custom_obstacle_shape/scenario.yaml
name: between-rectangles
plugins: [rectangle.py]
robots:
  start: [[0, 0], [0, 1], [1, 0], [1, 1]]
  radius: 0.15
formation:
  positions: [[0, 0], [0, 1], [1, 0], [1, 1]]
  edges: [[0, 1], [1, 3], [3, 2], [2, 0]]
goal:
  position: [9, 0.5]
world:
  obstacles:
    - rectangle: {center: [4, 2.4], size: [2, 0.6], angle: 0.5}
    - rectangle: {center: [5.5, -1.6], size: [1.5, 0.5], angle: -0.3}
controller:
  gains: {c_f: 5, c_p: 0.4, c_i: 0.05, c_alpha: 20, c_zeta: 10}
sim: {t_max: 90}
