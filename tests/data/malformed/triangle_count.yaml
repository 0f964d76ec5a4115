# expect: formation.count: shape 'triangle' (figure 5) has 6 robots
schema_version: 1
formation: {template: triangle, count: 7}
follow: {template: triangle}
