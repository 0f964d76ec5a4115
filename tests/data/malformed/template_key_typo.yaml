# expect: formation.spacnig: unknown key; did you mean 'spacing'
schema_version: 1
formation: {template: v, count: 5, spacnig: 1.0}
follow: {template: nearest}
