# expect: robots[3].follow[0].robot: unknown robot id 7
schema_version: 1
robots:
  - {id: 0, pose: [0, 0, 0]}
  - {id: 1, pose: [-1, 0, 0], follow: [{robot: 0, distance: 1, angle: 180}]}
  - {id: 2, pose: [-2, 0, 0], follow: [{robot: 1, distance: 1, angle: 180}]}
  - {id: 3, pose: [-3, 0, 0], follow: [{robot: 7, distance: 1, angle: 180}]}
