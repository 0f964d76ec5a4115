# expect: follow.edges.1: robot 1 cannot follow itself
schema_version: 1
formation: {template: column, count: 3}
follow:
  edges: {1: [1], 2: [1]}
