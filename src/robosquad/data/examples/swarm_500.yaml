# A swarm of 500 robots: a grid of 20 ranks x 25 files following a nearest-slot tree,
# marching 22 m straight ahead (farther than the grid is deep).
# The follow tree is about 30 levels deep.
schema_version: 1
name: swarm_500
description: Swarm of 500 robots (20 x 25 grid, nearest-slot tree) marching straight
simulation: {dt: 0.1, steps: 720, seed: 0}
formation: {template: grid, rows: 20, cols: 25, spacing: 1.0}
follow: {template: nearest}
robots:
  - id: 0
    path: {template: "1", length: 22.0, speed: 0.3}
