# expect: simulation.steps
# expect: 10000000
schema_version: 1
simulation: {steps: 100000000000}
robots:
  - {id: 0, pose: [0, 0, 0]}
