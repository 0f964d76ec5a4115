# expect: robot.mass
# expect: greater than 0
# expect: -5
schema_version: 1
robot: {mass: -5}
robots:
  - {id: 0, pose: [0, 0, 0]}
