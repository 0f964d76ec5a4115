# expect: cycle
# expect: robots
schema_version: 1
robots:
  - {id: 0, pose: [0, 0, 0]}
  - {id: 1, pose: [-1, 0, 0], follow: [{robot: 2, distance: 1, angle: 0}]}
  - {id: 2, pose: [-2, 0, 0], follow: [{robot: 1, distance: 1, angle: 180}]}
