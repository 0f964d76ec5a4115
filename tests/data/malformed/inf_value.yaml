# expect: controller.max_force: expected a finite number
schema_version: 1
controller: {max_force: .inf}
robots:
  - {id: 0, pose: [0, 0, 0]}
