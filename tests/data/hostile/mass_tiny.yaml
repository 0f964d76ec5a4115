# expect: robot.mass
# expect: at least 1e-06
schema_version: 1
robot: {mass: 1e-300}
robots:
  - {id: 0, pose: [0, 0, 0], path: {mode: speed-time, segments: [{speed: 0.3, duration: 5}]}}
  - {id: 1, pose: [-1, 0, 0], follow: [{robot: 0, distance: 1, angle: 180}]}
