# expect: formation.count
# expect: greater than or equal to 1
schema_version: 1
formation: {template: column, count: 0}
follow: {template: chain}
