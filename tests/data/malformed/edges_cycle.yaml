# expect: cycle
schema_version: 1
formation: {template: column, count: 3}
follow:
  edges: {1: [2], 2: [1]}
