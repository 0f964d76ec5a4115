# expect: robots
# expect: valid list
schema_version: 1
robots: three robots in a column
