# expect: follow.template: unknown follow template 'two-leaders'; did you mean 'two-leader'
schema_version: 1
formation: {template: grid, rows: 3, cols: 2}
follow: {template: two-leaders}
