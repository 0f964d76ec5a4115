# command: sweep
# expect: replicates
name: many
base:
  schema_version: 1
  simulation: {steps: 3}
  robots: [{id: 0, pose: [0, 0, 0]}]
replicates: 1e6
