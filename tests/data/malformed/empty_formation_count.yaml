# expect: formation.count
# expect: at least 1
schema_version: 1
formation: {template: column, count: 0}
follow: {template: chain}
