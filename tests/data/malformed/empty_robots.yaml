# expect: robots: expected a list with at least 1 item
schema_version: 1
robots: []
