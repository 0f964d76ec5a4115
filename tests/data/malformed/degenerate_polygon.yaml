# expect: world.obstacles[0].polygon: polygon has zero area
schema_version: 1
world:
  obstacles:
    - polygon: [[0, 0], [1, 1], [2, 2]]
robots:
  - {id: 0, pose: [-5, 0, 0]}
