# expect: communication.orientation_error
# expect: less than or equal to 3.14
schema_version: 1
communication: {orientation_error: 10}
robots:
  - {id: 0, pose: [0, 0, 0]}
