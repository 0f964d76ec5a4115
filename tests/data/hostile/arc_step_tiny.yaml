# expect: robots[0].path.arc_step
# expect: 0.01 to 180
schema_version: 1
robots:
  - {id: 0, pose: [0, 0, 0], path: {template: '8', radius: 2, arc_step: 1e-9, mode: position-speed}}
