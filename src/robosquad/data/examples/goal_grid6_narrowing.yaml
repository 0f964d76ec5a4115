# A grid of 6 (1.3 m wide) is told to reach (30, 0) behind a wall whose only door is
# 1.0 m wide. No way keeps the grid's clearance (0.65 m + the 0.2 m margin from both
# door posts would need 1.7 m), but one keeps a single robot's (0.15 + 0.2 m), so the
# leader plans for a column (docs/model.md, "Narrowing"): the group switches to a
# column 7 m before the narrow part (its length, 5 m, plus 2 m), the leader slows to
# half its speed until the column is 7 m past it, and the group switches back to its
# grid on the way to the goal. Both switches are formation events the planner adds.
# Repulsion acts within 0.2 m: in the door a robot has 0.35 m to either post.
schema_version: 1
name: goal_grid6_narrowing
description: Grid of 6 narrows to a column for a 1.0 m door and re-forms after it (goal path)
simulation: {dt: 0.1, steps: 2000, seed: 0}
formation: {template: grid, rows: 3, cols: 2, spacing: 1.0}
follow: {template: nearest}
controller: {avoid: {influence: 0.2}}
robots:
  - id: 0
    path:
      goal: {to: [30.0, 0.0], speed: 0.25}
world:
  bounds: [-4, -8, 34, 8]
  walls: true
  obstacles:   # the wall at x = 10..10.4, its door from y = -0.5 to y = 0.5
    - polygon: [[10.0, -8.0], [10.4, -8.0], [10.4, -0.5], [10.0, -0.5]]
    - polygon: [[10.0, 0.5], [10.4, 0.5], [10.4, 8.0], [10.0, 8.0]]
