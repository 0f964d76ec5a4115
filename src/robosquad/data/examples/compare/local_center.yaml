# The thesis' proposal for future work (ch. 6), local center following, checked:
# each robot tracks its offset from the centre of its k nearest visible robots.
# k = 1 .. 5 against unit-center (the whole visible group) and Tang's neighbor
# following, on the thesis' groups and paths, with and without sensor noise.
#   robosquad compare examples/compare/local_center.yaml --out out/local_center
# docs/compare.md ("Is local center following valid?") reads this comparison.
name: local_center
description: >-
  Local center following for k = 1 to 5 against unit-center and neighbor following,
  thesis groups A, B, C on the paths 1, L and 8, robot-sensor noise 0 and 0.002.
controllers:
  neighbor-following: {law: neighbor-following}
  unit-center: {law: unit-center}
  local-center-k1: {law: local-center, params: {k: 1}}
  local-center-k2: {law: local-center, params: {k: 2}}
  local-center-k3: {law: local-center, params: {k: 3}}
  local-center-k4: {law: local-center, params: {k: 4}}
  local-center-k5: {law: local-center, params: {k: 5}}
reference: neighbor-following
scenarios:
  thesis: {groups: [A, B, C], paths: ["1", L, "8"], follow: nearest}
noise:
  fields: [sensing.robot.distance_variance, sensing.robot.angle_variance]
  levels: [0.0, 0.002]
communication: [on]
replicates: 4
base_seed: 1995
interval: t
confidence: 0.95
