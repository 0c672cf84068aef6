# The thesis' numerical example with the noisy sensing of noisy_ideal.py (3 cm SD on every vector).
#     .venv/bin/omniform run examples/05_custom_sensing/scenario.yaml -n 20
name: thesis-numerical-noisy
plugins: [noisy_ideal.py]
robots:
  start: [[5, 10], [5, 12], [2, 10], [2, 12]]
formation:
  positions: [[0, 0], [0, 3], [-2, 0], [-2, 3]]
  edges: [[0, 1], [0, 2], [1, 3], [2, 3]]
goal:
  position: [0, 0]
world:
  obstacles:
    - circle: {center: [4, 7], radius: 0.75}
    - circle: {center: [1, 4], radius: 0.75}
controller:
  gains: {c_f: 10, c_p: 1, c_i: 0.9, c_d: 0, c_alpha: 400, c_zeta: 10}
sensing: {mode: noisy-ideal}
sim: {t_max: 120}
