name: hexagon-field
description: |
  Six robots in a regular hexagon (circumradius 1.5 m) cross a field of six circular obstacles to (14, 0).
  Ring graph plus the three long diagonals; obstacle surfaces are at least 2.5 m apart, and one
  obstacle sits right on the straight line to the goal.
robots:
  # start in the desired shape, centroid at (0, 0)
  start: [[1.5, 0.0], [0.75, 1.299038], [-0.75, 1.299038], [-1.5, 0.0], [-0.75, -1.299038], [0.75, -1.299038]]
  radius: 0.15
formation:
  positions: [[1.5, 0.0], [0.75, 1.299038], [-0.75, 1.299038], [-1.5, 0.0], [-0.75, -1.299038], [0.75, -1.299038]]
  edges: [[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 0], [0, 3], [1, 4], [2, 5]]
goal:
  position: [14, 0]
world:
  obstacles:
    - circle: {center: [4.0, 1.5], radius: 0.4}
    - circle: {center: [4.5, -2.8], radius: 0.5}
    - circle: {center: [7.5, 0.0], radius: 0.6}
    - circle: {center: [8.0, 4.0], radius: 0.3}
    - circle: {center: [11.0, 2.2], radius: 0.5}
    - circle: {center: [11.0, -2.0], radius: 0.4}
sim: {t_max: 120}
