# expect: robots[0].physics.mass: expected a value greater than 0
schema_version: 1
formation: {template: column, count: 3}
follow: {template: chain}
robots:
  - {id: 2, physics: {mass: -1}}
