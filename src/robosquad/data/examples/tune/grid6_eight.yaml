# Tune the built-in law (neighbor following) for thesis group B: the grid of 6 on
# the "8", single following, with sensor noise on the leader readings.
#   robosquad tune examples/tune/grid6_eight.yaml --out out/tune_grid6
# 100 TPE trials, each 6 runs (one per training seed) in one engine batch; then the
# best parameters and the defaults on 16 held-out seeds. docs/tuning.md shows the result.
name: grid6_eight
description: neighbor following on the grid of 6 on the 8, tuned for E_ave with noisy sensing
scenarios:
  grid6: ../groupB_grid6_eight.yaml       # relative to this file (or an example's name)
overrides:                                # set in every scenario, for the defaults too
  sensing.robot.distance_variance: 0.02
  sensing.robot.angle_variance: 0.02
parameters:                               # dotted scenario paths -> bounds
  controller.max_force: {low: 5.0, high: 60.0}                     # F_max, eq. 3.11 (N)
  controller.controlled_radius: {low: 0.3, high: 3.0, log: true}  # r = d_max (m)
  controller.turn_length: {low: 0.05, high: 0.5, log: true}       # l (m); default d / 2
  controller.weights.avoid: {low: 0.0, high: 2.0}                  # W_avoid, eq. 4.1
  controller.avoid.max_force: {low: 0.0, high: 80.0}               # repulsion at contact (N)
objective:
  metric: average_formation_error         # E_ave, eq. 5.1 (m)
  extras: {collisions.total: 0.01, roughness: 0.001}
seeds: {train: 6, held_out: 16, base_seed: 2026}
sampler: {kind: tpe, seed: 2026, startup_trials: 20}
trials: 100
