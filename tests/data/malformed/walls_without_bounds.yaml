# expect: world.walls: true needs bounds
schema_version: 1
world: {walls: true}
robots:
  - {id: 0, pose: [0, 0, 0]}
