# The column of 3 on the "8" with the noise of grid6_eight_noise.yaml: each follower
# follows the robot ahead of it (0.01 m^2 on the leader distance, 0.01 rad^2 on its
# bearing; communication on). One of the two tasks of docs/learning.md.
schema_version: 1
name: column3_eight_noise
description: Column of 3 on the "8" (loops of 5 m), robot-sensor noise 0.01 / 0.01
simulation: {dt: 0.1, steps: 2090, seed: 0}
formation: {template: column, count: 3, spacing: 1.0}
follow: {template: nearest}
sensing:
  robot: {distance_variance: 0.01, angle_variance: 0.01}
robots:
  - id: 0
    path: {template: "8", radius: 5.0, speed: 0.3}
