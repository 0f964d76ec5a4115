# expect: robtos: unknown key; did you mean 'robots'
schema_version: 1
robtos:
  - {id: 0, pose: [0, 0, 0]}
robots:
  - {id: 0, pose: [0, 0, 0]}
