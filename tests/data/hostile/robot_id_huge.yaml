# expect: robots[0].id
schema_version: 1
robots:
  - {id: 100000000000000000000000, pose: [0, 0, 0]}
