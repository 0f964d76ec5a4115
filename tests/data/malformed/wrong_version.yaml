# expect: schema_version: unsupported schema version
# expect: (got 7)
schema_version: 7
robots:
  - {id: 0, pose: [0, 0, 0]}
