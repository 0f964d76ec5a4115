# expect: world.obstacles[1]: expected an obstacle
schema_version: 1
world:
  obstacles:
    - polygon: [[0, 0], [1, 0], [1, 1]]
    - circle: {center: [3, 3], radius: 1}
robots:
  - {id: 0, pose: [-5, 0, 0]}
