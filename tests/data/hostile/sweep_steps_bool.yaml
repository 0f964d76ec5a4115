# command: sweep
# expect: steps
name: b
base:
  schema_version: 1
  simulation: {steps: 3}
  robots: [{id: 0, pose: [0, 0, 0]}]
steps: true
