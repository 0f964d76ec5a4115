# expect: robots[1].follow[0]
# expect: from its slot in the formation
schema_version: 1
formation:
  slots: {0: [0, 0], 1: [-1, 0]}
robots:
  - {id: 0, pose: [0, 0, 0]}
  - {id: 1, pose: [-1, 0, 0], follow: [{robot: 0, distance: 2, angle: 180}]}
