# expect: follow.edges: robots 2 have no leader
schema_version: 1
formation: {template: column, count: 3}
follow:
  edges: {1: [0]}
