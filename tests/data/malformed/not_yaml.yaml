# expect: not valid YAML at line 5
schema_version: 1
robots:
  - {id: 0, pose: [0, 0, 0]
