# expect: robots[0].id
schema_version: 1
robots:
  - {id: 1e23, pose: [0, 0, 0]}
