# expect: simulation.dt
# expect: 'fast'
schema_version: 1
simulation: {dt: fast}
robots:
  - {id: 0, pose: [0, 0, 0]}
