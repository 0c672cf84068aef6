# The controller of goal_seeker.py, named in a scenario: the plugin registers it before the scenario
# is validated, so `controller.type: goal-seeker` is valid here (and nowhere else). Run with
#     .venv/bin/omniform run examples/03_custom_controller/scenario.yaml
name: goal-seeker-square
plugins: [goal_seeker.py]
robots:
  start: [[0, 0], [0, 1], [1, 0], [1, 1]]
  radius: 0.15
formation:
  positions: [[0, 0], [0, 1], [1, 0], [1, 1]]
  edges: [[0, 1], [1, 3], [3, 2], [2, 0]]
goal:
  position: [6.5, 0.5]
world:
  obstacles:
    - circle: {center: [3.5, 2.2], radius: 0.5}
controller:
  type: goal-seeker
  gains: {c_f: 2}
sim: {t_max: 60}
