# expect: robots[0].path.segments[0].duration
schema_version: 1
robots:
  - {id: 0, pose: [0, 0, 0], path: {mode: speed-time, segments: [{speed: 1, turn_rate: 1, duration: 3e9}]}}
