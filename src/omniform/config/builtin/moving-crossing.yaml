name: moving-crossing
description: |
  The 4-robot thesis formation (as a 1.5 m square) drives from (0, 0) to (12, 0) while a circle crosses its path.
  The obstacle (radius 0.5) starts at (6, 5) and moves with constant velocity (0, -0.4) m/s, so it
  reaches the straight path at about t = 12.5 s, when the formation is close by.
robots:
  start: [[0.75, -0.75], [0.75, 0.75], [-0.75, -0.75], [-0.75, 0.75]]
  radius: 0.15
formation:
  positions: [[0, 0], [0, 1.5], [-1.5, 0], [-1.5, 1.5]]
  edges: [[0, 1], [0, 2], [1, 3], [2, 3]]
goal:
  position: [12, 0]
world:
  obstacles:
    - circle: {center: [6, 5], radius: 0.5}
      motion: {velocity: [0, -0.4]}
sim: {t_max: 120}
