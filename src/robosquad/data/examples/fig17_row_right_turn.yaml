# Thesis figure 17: a row of 3 robots makes a right turn in an empty world.
# Robot 0 leads from the middle of the row; robots 1 (left) and 2 (right) follow it.
schema_version: 1
name: fig17_row_right_turn
description: Row of 3 makes a right turn, no obstacles (fig. 17)
simulation: {dt: 0.1, steps: 620, seed: 0}
formation:
  template: front       # line abreast; 0 in the middle, 1 on its left, 2 on its right
  count: 3
  spacing: 1.0
follow:
  template: nearest     # 1 and 2 both follow 0
robots:
  - id: 0
    # radius 3 m: the outer robot (4 m from the centre) needs 0.4 m/s < 0.5 m/s
    path: {template: turn, before: 6.0, angle: -90, radius: 3.0, after: 8.0, speed: 0.3}
