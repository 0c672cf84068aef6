# A scenario written by hand (SPEC §3, docs/scenarios.md): three robots in a triangle drive past a
# wall end and a moving disc to a goal. Run it with
#     .venv/bin/omniform run examples/02_scenario_file/scenario.yaml
name: triangle-past-a-wall
robots:
  start: [[0, 0], [0, 1.2], [1, 0.6]]
  radius: 0.2
formation:
  positions: [[0, 0], [0, 1.2], [1, 0.6]]
  edges: [[0, 1], [1, 2], [2, 0]]
goal:
  position: [9, 0.6]
world:
  obstacles:
    - segment: {from: [4, -3], to: [4, -0.4]}
    - circle: {center: [6.5, 3], radius: 0.4}
      motion: {velocity: [0, -0.25]}
controller:
  gains: {c_f: 5, c_p: 0.4, c_i: 0.05, c_alpha: 20, c_zeta: 10}
sim: {t_max: 90}
