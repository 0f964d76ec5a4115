# Thesis figures 28/29 (top): a grid of 6 moves straight through obstacles with
# single neighbour following (1, 2 follow 0; 3, 4 follow 2; 5 follows 4).
schema_version: 1
name: fig28_grid6_obstacles_single
description: Grid of 6 through obstacles, single neighbour following (figs. 28/29, top)
simulation: {dt: 0.1, steps: 790, seed: 0}
formation: {template: grid, rows: 3, cols: 2, spacing: 1.0}
follow: {template: nearest}
robots:
  - id: 0
    path: {template: "1", length: 24.0, speed: 0.3, mode: position-speed}
world:
  obstacles:     # the leader's lane is y = 0, the second file's y = -1
    - ngon: {center: [5.0, -0.5], radius: 0.25, sides: 6}             # between the files
    - ngon: {center: [9.0, -1.6], radius: 0.4, sides: 4, rotation: 45} # right of the grid
    - polygon: [[12.5, 0.45], [13.3, 0.45], [13.3, 1.1], [12.5, 1.1]]  # left of the grid
    - ngon: {center: [16.5, -0.5], radius: 0.3, sides: 5}             # between the files
    - ngon: {center: [20.0, 0.7], radius: 0.35, sides: 6}
