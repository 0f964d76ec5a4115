# expect: self-referencing alias
schema_version: 1
robots: &r [{id: 0, pose: [0, 0, 0]}, *r]
