# command: sweep
# expect: more than the limit of 100000
# expect: --max-runs
name: huge
base:
  schema_version: 1
  simulation: {steps: 3}
  robots: [{id: 0, pose: [0, 0, 0]}]
grid:
  sensing.robot.distance_variance: {start: 0, stop: 1, num: 100000}
  sensing.robot.angle_variance: {start: 0, stop: 1, num: 100000}
  sensing.obstacle.angle_variance: {start: 0, stop: 1, num: 100000}
