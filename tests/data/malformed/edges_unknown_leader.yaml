# expect: follow.edges.2: unknown leader id 5
schema_version: 1
formation: {template: column, count: 3}
follow:
  edges: {1: [0], 2: [5]}
