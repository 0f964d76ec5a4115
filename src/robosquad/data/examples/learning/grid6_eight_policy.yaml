# The same task with the followers on the learned policy (train.py writes policy.npz);
# the group leader keeps neighbor following, which drives its path as in training.
# The weights path is relative to the directory robosquad runs in; a path under
# examples/ that is not there names the shipped file (so this runs from anywhere).
schema_version: 1
name: grid6_eight_policy
description: Grid of 6 on the "8" with noise, followers on the learned policy of examples/learning
simulation: {dt: 0.1, steps: 2090, seed: 0}
formation: {template: grid, rows: 3, cols: 2, spacing: 1.0}
follow: {template: nearest}
sensing:
  robot: {distance_variance: 0.01, angle_variance: 0.01}
controller:
  law: policy
  laws:
    policy: {weights: examples/learning/policy.npz}
robots:
  - id: 0
    law: neighbor-following
    path: {template: "8", radius: 5.0, speed: 0.3}
