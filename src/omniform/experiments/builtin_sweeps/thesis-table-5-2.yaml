name: thesis-table-5-2
description: |
  Thesis Table 5.2: start noise SD 2 m, c_f in {8, 9, 10} x c_I in {0.7, 0.8, 0.9, 1.0}, 100 episodes per cell.
  Both controller variants (third grid key): `thesis` (equations as written) and `default` (with fixes).
  Common random numbers: every cell uses seeds 0..99. Thesis column totals: 134/300, 128/300, 129/300, 133/300.
base: thesis-numerical
set:
  robots.start_noise_sd: 2.0
  sim.t_max: 300            # the thesis ran a fixed 0-300 s: no stall stop
  success.stall_time: null
grid:
  controller.gains.c_f: [8, 9, 10]
  controller.gains.c_i: [0.7, 0.8, 0.9, 1.0]
  controller.variant: [thesis, default]
episodes: 100
seed: {base: 0, per_cell: same}
chunk: 100
