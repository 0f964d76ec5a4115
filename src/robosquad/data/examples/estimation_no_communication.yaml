# Estimation only: communication is off, so each follower estimates its leader's
# heading and speed from two consecutive position measurements and its own odometry
# (thesis 3.2.6). Noise-free sensors; a column of 3 in a chain on a gentle turn.
schema_version: 1
name: estimation_no_communication
description: Line of 3 with communication off (leader heading and speed estimated), gentle left turn
simulation: {dt: 0.1, steps: 670, seed: 0}
communication: {enabled: false}
formation: {template: front, count: 3, spacing: 1.0}
follow: {template: nearest}
robots:
  - id: 0
    path: {template: turn, before: 6.0, angle: 60, radius: 6.0, after: 8.0, speed: 0.3}
