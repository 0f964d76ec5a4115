# expect: robots[0].follow[0].robot: robot 0 cannot follow itself
schema_version: 1
robots:
  - {id: 0, pose: [0, 0, 0], follow: [{robot: 0, distance: 1, angle: 0}]}
