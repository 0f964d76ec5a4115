# expect: world.obstacles[0].polygon: polygon's edges cross each other
schema_version: 1
world:
  obstacles:
    # a bow tie whose second and fourth edges cross
    - polygon: [[0, 0], [2, 2], [2, 0], [0, 3]]
robots:
  - {id: 0, pose: [-5, 0, 0]}
