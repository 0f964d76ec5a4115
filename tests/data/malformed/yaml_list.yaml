# expect: expected a mapping of scenario keys at the top level, got a YAML list
- schema_version: 1
- robots: []
