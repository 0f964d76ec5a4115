# expect: follow.edges[1]: too few values; expected [follower, leader]
schema_version: 1
formation: {template: column, count: 3}
follow:
  edges: [[1, 0], [2]]
