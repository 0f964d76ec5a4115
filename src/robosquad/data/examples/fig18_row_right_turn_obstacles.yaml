# Thesis figure 18: the row of figure 17 on the same path through scattered obstacles.
# Robots give way to the obstacles, the row bends, and re-forms once past them.
schema_version: 1
name: fig18_row_right_turn_obstacles
description: Row of 3 makes a right turn through obstacles, disturbed then recovers (fig. 18)
simulation: {dt: 0.1, steps: 615, seed: 0}
formation:
  template: front
  count: 3
  spacing: 1.0
follow:
  template: nearest
robots:
  - id: 0
    path: {template: turn, before: 6.0, angle: -90, radius: 3.0, after: 8.0, speed: 0.3, mode: position-speed}
world:
  obstacles:
    - ngon: {center: [2.5, 1.35], radius: 0.35, sides: 6}          # in robot 1's lane
    - ngon: {center: [4.5, -1.4], radius: 0.4, sides: 4, rotation: 45}  # in robot 2's lane
    - polygon: [[10.1, -5.0], [10.6, -5.0], [10.6, -4.4], [10.1, -4.4]]  # after the turn
    - ngon: {center: [7.7, -8.0], radius: 0.35, sides: 5}
