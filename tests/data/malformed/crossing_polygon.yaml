# expect: world.obstacles[0].polygon: the edges cross each other
schema_version: 1
world:
  obstacles:
    # a bow tie whose second and fourth edges cross: the robots sense and collide with
    # it (even-odd inside), but a goal path cannot be planned round it
    - polygon: [[0, 0], [2, 2], [2, 0], [0, 3]]
robots:
  - {id: 0, pose: [-5, 0, 0], path: {goal: {to: [5.0, 0.0], speed: 0.3}}}
