# A wedge of 7 passes a 1.5 m door in a wall that spans the walled world. The leader
# is told only the goal behind the wall; it plans through the door because that is the
# only way its group fits: the wall grown by the wedge's half-width (3 ranks x 0.6 m x
# sin 15 deg + a 0.1 m robot radius + the 0.1 m margin = 0.67 m) leaves a gap of 0.17 m
# for the leader's path. The door is off the straight line, so the plan bends twice.
# The wedge is dense: the two robots of its first rank are 0.31 m apart (0.11 m between
# their rims), so repulsion acts only within 0.1 m. Slots inside each other's avoid
# influence could not come to rest at the goal: their attraction would balance the
# repulsion, which the escape behavior reads as a local minimum (docs/model.md,
# "Arrival").
schema_version: 1
name: goal_wedge7_door
description: Wedge of 7 plans its way through a 1.5 m door in a wall (goal path)
simulation: {dt: 0.1, steps: 1200, seed: 0}
robot: {diameter: 0.2}
controller: {avoid: {influence: 0.1}}
formation: {template: v, count: 7, spacing: 0.6, angle: 15}
follow: {template: nearest}
robots:
  - id: 0
    path:
      goal: {to: [18.0, 0.0], speed: 0.25}
      margin: 0.1
world:
  bounds: [-4, -8, 22, 8]
  walls: true
  obstacles:   # the wall at x = 10..10.4, its door from y = 1.25 to y = 2.75
    - polygon: [[10.0, -8.0], [10.4, -8.0], [10.4, 1.25], [10.0, 1.25]]
    - polygon: [[10.0, 2.75], [10.4, 2.75], [10.4, 8.0], [10.0, 8.0]]
