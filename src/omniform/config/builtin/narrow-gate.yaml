name: narrow-gate
description: |
  A line of five robots, 4.4 m wide, meets a wall whose 2.5 m gate lies on the straight way to the goal: the line turns 80° to pass it and re-forms behind it (`planning.squeeze`).
  Five robots 1 m apart in a line across the direction of travel (body radius 0.2 m; each linked to
  its two nearest), package default gains. The wall at x = 6 runs from y = 1.25 to 5 and from
  y = -1.25 to -5; start centroid (0, 0), goal (14, 0). The gate is narrower than the formation:
  the reactive controller alone drives the line into it and stalls at the wall. The straight line
  is blocked for the formation footprint (2.2 m), so `planning.enabled: auto` (the default)
  engages the planner; the squeeze (`planning.squeeze: true`, the default) turns the line 80°
  through the gate in 47 s, where the footprint's path round the end of the wall takes 73 s
  (`--set planning.squeeze=false`; with sensing.mode lidar the team goes round: no turns there).
robots:
  start_centroid: [0, 0]
  radius: 0.2
  start_noise_sd: 0.05
formation:
  shape: {type: line, n: 5, spacing: 1.0}
  graph: knn(2)
goal:
  position: [14, 0]
world:
  obstacles:
    - segment: {from: [6, 1.25], to: [6, 5]}
    - segment: {from: [6, -1.25], to: [6, -5]}
sim: {t_max: 150}
