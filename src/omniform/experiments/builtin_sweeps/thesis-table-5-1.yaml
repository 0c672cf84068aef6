name: thesis-table-5-1
description: |
  Thesis Table 5.1: start noise SD 1 m, c_f in {8..12} x c_alpha in {300, 400, 500}, 100 episodes per cell.
  Both controller variants (third grid key): `thesis` (equations as written) and `default` (with fixes).
  Common random numbers: every cell uses seeds 0..99. Thesis column totals: 219/500, 232/500, 219/500.
base: thesis-numerical
set:
  robots.start_noise_sd: 1.0
  sim.t_max: 300            # the thesis ran a fixed 0-300 s: no stall stop
  success.stall_time: null
grid:
  controller.gains.c_f: [8, 9, 10, 11, 12]
  controller.gains.c_alpha: [300, 400, 500]
  controller.variant: [thesis, default]
episodes: 100
seed: {base: 0, per_cell: same}
chunk: 100
