# expect: robots[0].pose[0]: expected a finite number
schema_version: 1
robots:
  - {id: 0, pose: [.nan, 0, 0]}
