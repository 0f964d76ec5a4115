# expect: formation.count
# expect: less than or equal to 1000000
schema_version: 1
formation: {template: column, count: 100000000}
follow: {template: chain}
