# Group B of the thesis' experiments: a grid of 6 (3 ranks of 2) on the "8" path.
# Single following as in fig. 26: 1 and 2 follow 0, 3 and 4 follow 2, 5 follows 4.
# Loops of radius 5 m (5 x the grid's width) keep the turn distortion small.
schema_version: 1
name: groupB_grid6_eight
description: Group B, grid of 6 (3 x 2) on the "8" path (two loops of radius 5 m), single following
simulation: {dt: 0.1, steps: 2090, seed: 0}
formation: {template: grid, rows: 3, cols: 2, spacing: 1.0}
follow: {template: nearest}
robots:
  - id: 0
    path: {template: "8", radius: 5.0, speed: 0.3}
