name: grid-100
description: |
  One hundred robots in a 10 × 10 grid (1 m spacing) cross a field of five posts to (30, 0).
  The formation is written as a shape and its graph as a rule (Delaunay triangulation: each robot
  linked to its geometric neighbours, a rigid graph of 261 edges); the robots start in formation, each
  start scattered by 0.1 m (SD).
robots:
  start_centroid: [0, 0]
  radius: 0.15
  start_noise_sd: 0.1
formation:
  shape: {type: grid, n: 100, spacing: 1.0}
  graph: delaunay
goal:
  position: [30, 0]
world:
  obstacles:
    - circle: {center: [10.0, 0.5], radius: 0.2}
    - circle: {center: [12.5, -2.5], radius: 0.2}
    - circle: {center: [14.0, 3.0], radius: 0.2}
    - circle: {center: [17.0, -0.5], radius: 0.2}
    - circle: {center: [19.5, 2.0], radius: 0.2}
sim: {t_max: 200}
