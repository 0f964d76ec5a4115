# Group A of the thesis' experiments (ch. 5): a line of 3 on the "L" path.
# The corner radius (4 m) is twice the line's width, so the noise-free error stays small.
schema_version: 1
name: groupA_line3_L
description: Group A, line of 3 on the "L" path (10 m, left turn of radius 4 m, 10 m)
simulation: {dt: 0.1, steps: 605, seed: 0}
formation: {template: front, count: 3, spacing: 1.0}
follow: {template: nearest}
robots:
  - id: 0
    path: {template: L, leg1: 10.0, leg2: 10.0, radius: 4.0, side: left, speed: 0.3}
