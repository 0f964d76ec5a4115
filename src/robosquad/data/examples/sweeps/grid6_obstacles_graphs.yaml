# Two base scenarios (single vs two-leader following through obstacles, thesis
# figs. 28/29) crossed with an explicit list of noise settings and a prediction
# switch: 2 bases x 3 points x 2 (prediction) x 4 seeds = 48 runs.
name: grid6_obstacles_graphs
bases:
  single: ../fig28_grid6_obstacles_single.yaml
  two_leader: ../fig29_grid6_obstacles_two_leader.yaml
runs:
  - {sensing.robot.distance_variance: 0.0, sensing.robot.angle_variance: 0.0}
  - {sensing.robot.distance_variance: 0.001, sensing.robot.angle_variance: 0.001}
  - {sensing.robot.distance_variance: 0.01, sensing.robot.angle_variance: 0.01}
grid:
  controller.prediction: [true, false]  # a structural field: a separate engine batch per value
replicates: 4
seed_scheme: common                     # replicate r uses the same seed at every point and base
metrics: [average_formation_error, roughness, collisions.robot_robot, collisions.robot_obstacle]
