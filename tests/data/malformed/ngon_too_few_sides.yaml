# expect: world.obstacles[0].ngon.sides: expected a value greater than or equal to 3
schema_version: 1
world:
  obstacles:
    - ngon: {center: [3, 0], radius: 1, sides: 2}
robots:
  - {id: 0, pose: [0, 0, 0]}
