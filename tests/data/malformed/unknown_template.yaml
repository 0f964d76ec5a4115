# expect: formation.template: unknown formation template 'gird'; did you mean 'grid'
schema_version: 1
formation: {template: gird, rows: 2, cols: 3}
follow: {template: nearest}
