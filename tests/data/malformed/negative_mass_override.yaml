# expect: robots[0].physics.mass
schema_version: 1
robots:
  - {id: 0, pose: [0, 0, 0], physics: {mass: -1}}
