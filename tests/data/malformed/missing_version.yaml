# expect: schema_version: required in scenario files
robots:
  - {id: 0, pose: [0, 0, 0]}
