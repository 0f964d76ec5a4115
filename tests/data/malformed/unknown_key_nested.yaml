# expect: controller.predictoin: unknown key; did you mean 'prediction'
schema_version: 1
controller: {predictoin: false}
robots:
  - {id: 0, pose: [0, 0, 0]}
