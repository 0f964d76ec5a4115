# expect: robots[1].folow: unknown key; did you mean 'follow'
schema_version: 1
robots:
  - {id: 0, pose: [0, 0, 0]}
  - {id: 1, pose: [-1, 0, 0], folow: [{robot: 0, distance: 1, angle: 180}]}
