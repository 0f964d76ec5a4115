# expect: robots[0].pose[0]
# expect: less than or equal to 10000000
schema_version: 1
robots:
  - {id: 0, pose: [1e308, 0, 0]}
