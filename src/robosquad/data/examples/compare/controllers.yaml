# Tang's neighbor following and the six baseline laws (neighbor-referenced also with
# the feed-forward the other slot laws have, leader-referenced also on the robot sensor
# alone, without the leader's position by radio) on the thesis' groups A, B, C
# (line of 3, grid of 6, pyramid of 10) and paths "1", "L", "8", at three
# sensor-noise levels, with and without communication, on the same seeds
# (common random numbers).
#   robosquad compare examples/compare/controllers.yaml --out out/compare
# docs/compare.md shows this comparison's overview table and how long it took.
name: controllers
description: >-
  Tang's neighbor following against six baseline laws, thesis groups A, B, C on
  the paths 1, L and 8, robot-sensor noise 0 / 0.002 / 0.01, communication on and off.
controllers:
  neighbor-following: {law: neighbor-following}
  leader-referenced: {law: leader-referenced}
  leader-referenced-sensor: {law: leader-referenced, params: {radio_position: false}}
  neighbor-referenced: {law: neighbor-referenced}
  neighbor-referenced-ff: {law: neighbor-referenced, params: {feed_forward: true}}
  unit-center: {law: unit-center}
  local-center: {law: local-center, params: {k: 3}}
  consensus: {law: consensus, params: {gain: 0.5}}
  distance-rigid: {law: distance-rigid, params: {graph: range}}
reference: neighbor-following
scenarios:
  thesis: {groups: [A, B, C], paths: ["1", L, "8"], follow: nearest}
noise:
  fields: [sensing.robot.distance_variance, sensing.robot.angle_variance]
  levels: [0.0, 0.002, 0.01]
communication: [on, off]
replicates: 4
base_seed: 1995
interval: t
confidence: 0.95
