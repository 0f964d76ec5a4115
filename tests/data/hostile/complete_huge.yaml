# expect: follow graph 'complete'
# expect: at most 1000000
schema_version: 1
formation: {template: column, count: 200000}
follow: complete
