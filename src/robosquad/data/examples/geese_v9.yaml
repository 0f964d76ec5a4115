# A V of 9, the formation of Canada geese: the leader at the apex, four on each arm,
# each following the robot ahead of it on its arm. Position-time path mode.
schema_version: 1
name: geese_v9
description: V of 9 (geese), each robot follows the one ahead on its arm, position-time path
simulation: {dt: 0.1, steps: 720, seed: 0}
formation: {template: v, count: 9, spacing: 1.0, angle: 40}
follow: {template: nearest}
robots:
  - id: 0
    path: {template: turn, before: 6.0, angle: 45, radius: 8.0, after: 10.0, speed: 0.3, mode: position-time}
