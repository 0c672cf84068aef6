name: comms-degradation
description: |
  Issue 15: exp2-two-obstacles with lost and late messages, loss in {0, 0.1, 0.2, 0.3, 0.5} x delay in {0, 0.1, 0.3} s.
  Independent (Bernoulli) loss per directed link, no jitter, max_age 0.5 s (the default): what the
  team degrades to when the zeta and centroid messages age. Common random numbers: every cell uses
  seeds 0..199. The report writes the degradation figure (success and formation RMSE against loss,
  one line per delay): comms-degradation_degradation.png.
base: exp2-two-obstacles
grid:
  comms.loss: [0.0, 0.1, 0.2, 0.3, 0.5]
  comms.delay: [0.0, 0.1, 0.3]
episodes: 200
seed: {base: 0, per_cell: same}
chunk: 100
