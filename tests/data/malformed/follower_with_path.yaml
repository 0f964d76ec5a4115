# expect: robots[1].path: robot 1 follows other robots
schema_version: 1
robots:
  - {id: 0, pose: [0, 0, 0]}
  - id: 1
    pose: [-1, 0, 0]
    follow: [{robot: 0, distance: 1, angle: 180}]
    path: {mode: speed-time, segments: [{speed: 0.3, duration: 10}]}
