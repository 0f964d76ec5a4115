# expect: robots[1].id: no robot 9 in the formation
schema_version: 1
formation: {template: column, count: 3}
follow: {template: chain}
robots:
  - {id: 0, path: {template: "1", length: 5}}
  - {id: 9, path: {template: "1", length: 5}}
