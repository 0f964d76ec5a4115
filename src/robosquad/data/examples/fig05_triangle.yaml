# The 6-robot triangle of thesis figure 5, with the thesis' ids 1..6: robot 1 leads,
# 2 and 3 follow 1, 4 follows 2, 6 follows 3, and 5 follows both 2 and 3.
# The leader steers by waypoints (position-speed mode) along a gentle "L".
schema_version: 1
name: fig05_triangle
description: Triangle of 6 from fig. 5 (robot 5 follows 2 and 3), position-speed path
simulation: {dt: 0.1, steps: 540, seed: 0}
formation:
  template: triangle
  spacing: 1.0
  ids: [1, 2, 3, 4, 5, 6]
follow: {template: triangle}
robots:
  - id: 1
    path: {template: L, leg1: 10.0, leg2: 8.0, radius: 4.0, side: left, speed: 0.3, mode: position-speed}
