# expect: sensing.robot.range
schema_version: 1
sensing: {robot: {range: [1, 2]}}
robots:
  - {id: 0, pose: [0, 0, 0]}
