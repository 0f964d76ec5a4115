# expect: robots[0].path.radius: expected a positive number
schema_version: 1
formation: {template: grid, rows: 3, cols: 2}
follow: {template: nearest}
robots:
  - {id: 0, path: {template: "8", radius: -5}}
