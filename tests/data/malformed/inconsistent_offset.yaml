# expect: robots[0].follow[0]
# expect: 1.41 m from its slot
schema_version: 1
formation: {template: grid, rows: 3, cols: 2}
follow: {template: nearest}
robots:
  - id: 3
    follow: [{robot: 1, distance: 1.0, angle: 90}]
