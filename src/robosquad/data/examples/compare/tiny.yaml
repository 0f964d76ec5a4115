# A small comparison: the built-in law with and without dynamic prediction
# (thesis 3.2.5), group A of the thesis on the "L" path, two noise levels,
# communication on and off, two seeds. 16 runs; seconds on a laptop.
name: tiny
description: neighbor following with and without prediction, group A on the L
controllers:
  prediction:
    law: neighbor-following
  no-prediction:
    law: neighbor-following
    overrides: {controller.prediction: false}
scenarios:
  thesis: {groups: [A], paths: [L]}
noise:
  fields: [sensing.robot.distance_variance, sensing.robot.angle_variance]
  levels: [0.0, 0.01]
communication: [on, off]
replicates: 2
steps: 200
