# Group C of the thesis' experiments: a pyramid of 10 (rows of 1, 2, 3, 4) on the "1" path.
schema_version: 1
name: groupC_pyramid10_one
description: Group C, pyramid of 10 (rows 1-2-3-4) on the straight "1" path (20 m)
simulation: {dt: 0.1, steps: 660, seed: 0}
formation: {template: pyramid, rows: 4, spacing: 1.0}
follow: {template: nearest}     # a shallow tree: every robot follows the nearest slot ahead
robots:
  - id: 0
    path: {template: "1", length: 20.0, speed: 0.3}
