# Thesis figure 9: a column of 3 robots; the leader turns left by 90 degrees.
# Both followers follow robot 0 (the thesis' sequence) WITHOUT dynamic prediction:
# they settle K_c * v = 2 s x 0.3 m/s = 0.6 m behind their slots.
schema_version: 1
name: fig09_column_no_prediction
description: Column of 3, leader turns left 90 deg, no dynamic prediction (fig. 9)
simulation:
  dt: 0.1
  steps: 600            # the thesis shows steps 0, 172, 351 and 598
  seed: 0
controller:
  prediction: false
sensing:
  robot:
    occlusion: false    # robot 2 follows robot 0 through robot 1, as in the thesis
formation:
  template: column
  count: 3
  spacing: 1.0          # m between neighbours
follow:
  edges: {1: [0], 2: [0]}
robots:
  - id: 0
    path: {template: turn, before: 6.0, angle: 90, radius: 2.0, after: 8.9, speed: 0.3}
