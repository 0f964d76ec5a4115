# A grid of 12 marching straight ahead; the middle robot (id 4) fails at 20 s and
# stays where it stopped, as an obstacle. With controller.repair: adopt the robots
# that followed it adopt its own leader at the composed offset and close up; with
# repair: none they stop behind it (docs/model.md, "Repair").
schema_version: 1
name: events_grid12_failure
description: Grid of 12 marching ahead; the middle robot (id 4) fails at 20 s and stops, the robots behind it adopt its leader (repair adopt)
simulation: {steps: 600}
controller: {repair: adopt}
formation: {template: grid, rows: 4, cols: 3, spacing: 1.0}
# each rank follows the robot ahead in its file; the front rank follows robot 0
follow: {edges: {1: [0], 2: [1], 3: [0], 4: [1], 5: [2], 6: [3], 7: [4], 8: [5], 9: [6],
                 10: [7], 11: [8]}}
robots:
  - id: 0
    path: {template: "1", length: 30, speed: 0.3}
events:
  - at: 20
    fail: {robots: [4], mode: stop}
