# expect: formation.angle: unknown key
# expect: rows
schema_version: 1
formation: {template: grid, rows: 2, cols: 2, angle: 30}
follow: {template: nearest}
