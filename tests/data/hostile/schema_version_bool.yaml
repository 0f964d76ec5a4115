# expect: schema_version: expected a number
schema_version: true
robots:
  - {id: 0, pose: [0, 0, 0], path: {mode: speed-time, segments: [{speed: 0.3, duration: 5}]}}
  - {id: 1, pose: [-1, 0, 0], follow: [{robot: 0, distance: 1, angle: 180}]}
