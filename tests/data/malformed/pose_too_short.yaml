# expect: robots[0].pose: too few values; expected [x (m), y (m), heading (deg)]
schema_version: 1
robots:
  - {id: 0, pose: [0, 0]}
