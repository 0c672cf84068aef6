name: wall-gap
description: |
  Four robots in a 1 m square pass a 3 m wide gap in a wall at x = 6 on their way from (0, 0) to (12, 0).
  The wall is two segments, from y = 1.5 to 8 and from y = -1.5 to -8; the gap is centred on the
  straight line from start to goal.
robots:
  start: [[0.5, -0.5], [0.5, 0.5], [-0.5, -0.5], [-0.5, 0.5]]
  radius: 0.15
formation:
  positions: [[0, 0], [0, 1], [-1, 0], [-1, 1]]
  edges: [[0, 1], [0, 2], [1, 3], [2, 3]]
goal:
  position: [12, 0]
world:
  obstacles:
    - segment: {from: [6, 1.5], to: [6, 8]}
    - segment: {from: [6, -1.5], to: [6, -8]}
sim: {t_max: 120}
