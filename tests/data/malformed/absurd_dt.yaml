# expect: simulation.dt
# expect: less than or equal to 10
schema_version: 1
simulation: {dt: 1000}
robots:
  - {id: 0, pose: [0, 0, 0]}
