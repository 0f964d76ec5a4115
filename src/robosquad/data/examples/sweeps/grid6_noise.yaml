# A noise grid on the grid of 6 (thesis group B on the "8", single following):
# 6 distance variances x 3 angle variances x 3 seeds = 54 runs.
#   robosquad sweep examples/sweeps/grid6_noise.yaml --out out/grid6_noise
#   robosquad results out/grid6_noise --csv out/grid6_noise/runs.csv
# The noise fields differ only between replicas, so each structural scenario (here
# just one) runs as a few vectorized engine batches.
name: grid6_noise
description: E_ave of the grid of 6 on the 8 over sensor distance x angle variance
base: ../groupB_grid6_eight.yaml        # relative to this file
grid:
  sensing.robot.distance_variance: {start: 0.0, stop: 0.1, num: 6}
  sensing.robot.angle_variance: [0.0, 0.05, 0.1]
replicates: 3
base_seed: 2026                         # seed of each run = hash(base_seed, run id)
metrics: [average_formation_error, max_formation_error, roughness, collisions.total, formation_lost]
