# expect: world.bounds: expected xmin < xmax
schema_version: 1
world: {bounds: [10, 0, -10, 5]}
robots:
  - {id: 0, pose: [0, 0, 0]}
