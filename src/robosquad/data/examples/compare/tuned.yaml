# Every law with its defaults and tuned with the same budget, on the grid of 6 on the L:
#   robosquad compare examples/compare/tuned.yaml --out out/tuned --tune 60
# (each controller's study: F_max, the controlled radius and the law's own parameters,
# 60 simulations on training seeds apart from the comparison's; docs/compare.md)
name: tuned
description: >-
  Tang's neighbor following and the six baseline laws on the grid of 6 on the L, robot-sensor
  noise 0.002 / 0.01, communication on and off, before and after tuning.
controllers:
  neighbor-following: {law: neighbor-following}
  leader-referenced: {law: leader-referenced}
  neighbor-referenced: {law: neighbor-referenced}
  neighbor-referenced-ff: {law: neighbor-referenced, params: {feed_forward: true}}
  unit-center: {law: unit-center}
  local-center: {law: local-center, params: {k: 3}}
  consensus: {law: consensus, params: {gain: 0.5}}
  distance-rigid: {law: distance-rigid, params: {graph: range}}
reference: neighbor-following
scenarios:
  thesis: {groups: [B], paths: [L], follow: nearest}
noise:
  fields: [sensing.robot.distance_variance, sensing.robot.angle_variance]
  levels: [0.002, 0.01]
communication: [on, off]
replicates: 4
base_seed: 1995
