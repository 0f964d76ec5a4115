# The task the example policy learns: group B of the thesis (grid of 6, single
# following, fig. 26) on the "8", with sensor noise from the middle of fig. 23's range
# (0.01 m^2 on the leader distance, 0.01 rad^2 on its bearing) and communication on.
schema_version: 1
name: grid6_eight_noise
description: Grid of 6 on the "8" (loops of 5 m), single following, robot-sensor noise 0.01 / 0.01
simulation: {dt: 0.1, steps: 2090, seed: 0}
formation: {template: grid, rows: 3, cols: 2, spacing: 1.0}
follow: {template: nearest}
sensing:
  robot: {distance_variance: 0.01, angle_variance: 0.01}
robots:
  - id: 0
    path: {template: "8", radius: 5.0, speed: 0.3}
