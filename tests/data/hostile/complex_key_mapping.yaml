# expect: a key must be a scalar
schema_version: 1
? {a: 1}
: 2
robots:
  - {id: 0, pose: [0, 0, 0], path: {mode: speed-time, segments: [{speed: 0.3, duration: 5}]}}
  - {id: 1, pose: [-1, 0, 0], follow: [{robot: 0, distance: 1, angle: 180}]}
