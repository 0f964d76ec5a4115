# expect: not valid YAML
# expect: duplicate key 'simulation'
schema_version: 1
simulation: {dt: 0.1}
simulation: {dt: 0.2}
robots:
  - {id: 0, pose: [0, 0, 0]}
