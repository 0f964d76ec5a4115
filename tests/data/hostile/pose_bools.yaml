# expect: robots[0].pose[0]: expected a number
# expect: robots[0].pose[2]
schema_version: 1
robots:
  - {id: 0, pose: [true, false, true]}
