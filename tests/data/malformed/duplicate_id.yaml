# expect: robots[1].id: duplicate robot id 0
schema_version: 1
robots:
  - {id: 0, pose: [0, 0, 0]}
  - {id: 0, pose: [1, 0, 0]}
