# expect: formation
# expect: slots
schema_version: 1
formation: {slots: {}}
follow: {template: chain}
