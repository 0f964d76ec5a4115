# The setups of the reproduced figures of Tang (1995), chapter 5. Physical and
# controller constants are NOT here: every figure uses the one parameter set of
# robosquad/experiments/thesis.py. Groups: line3, grid6, pyramid10, column3;
# paths: "1", "L", "8" (sizes in thesis.py) or an explicit builder; graphs: a
# template name of robosquad.scenario.templates or {follower index: [leaders]}.
# Noise axes are variances of the robot (leader) sensor: distance m^2, angle rad^2.

full: {levels: 11, seeds: 10}
quick: {levels: 3, seeds: 2}
base_seed: 1995                  # root of every run seed (common random numbers, see docs/reproduce.md)

fig10:
  title: "Column of 3, leader turns left 90 deg, without and with dynamic prediction"
  formation: column3
  # the thesis has 1 and 2 both follow 0; in a column robot 1 hides 0 from robot 2
  # (robot bodies occlude), so here 2 follows 1 (a chain); the lag is per link
  graph: {1: [0], 2: [1]}
  path: {builder: turn, before: 8.0, angle: 90.0, radius: 2.0, after: 12.0}
  speeds: [0.2, 0.4]               # m/s, the two leader speeds compared
  window: 10.0                     # s at the end of the run over which the steady lag is averaged

fig23:
  title: "E_ave over sensor distance x angle variance, communication on, prediction on"
  groups:
    line3_L: {formation: line3, path: L, graph: nearest, max_variance: [0.1, 0.1]}
    grid6_8: {formation: grid6, path: "8", graph: nearest, max_variance: [0.1, 0.1]}
    pyramid10_1: {formation: pyramid10, path: "1", graph: nearest, max_variance: [0.1, 0.1]}
  overrides: {}

fig24:
  title: "As fig 23, leader heading and speed estimated (no communication)"
  groups:
    line3_L: {formation: line3, path: L, graph: nearest, max_variance: [0.01, 0.01]}
    grid6_8: {formation: grid6, path: "8", graph: nearest, max_variance: [0.01, 0.01]}
    pyramid10_1: {formation: pyramid10, path: "1", graph: nearest, max_variance: [0.001, 0.001]}
  overrides: {communication.enabled: false}

fig25:
  title: "As fig 23 with a uniform +-0.05 rad error on the communicated relative orientation"
  groups:
    line3_L: {formation: line3, path: L, graph: nearest, max_variance: [0.1, 0.1]}
    grid6_8: {formation: grid6, path: "8", graph: nearest, max_variance: [0.1, 0.1]}
    pyramid10_1: {formation: pyramid10, path: "1", graph: nearest, max_variance: [0.1, 0.1]}
  overrides: {communication.orientation_error: 0.05}

fig27:
  title: "Grid of 6 on the 8: single, two-leader and complete neighbour following"
  groups:
    # fig 26 (erratum applied: in two-leader, 5 follows 4 and 3)
    single: {formation: grid6, path: "8", graph: {1: [0], 2: [0], 3: [2], 4: [2], 5: [4]}, max_variance: [0.1, 0.1]}
    two_leader: {formation: grid6, path: "8", graph: {1: [0], 2: [0], 3: [2, 1], 4: [2], 5: [4, 3]}, max_variance: [0.1, 0.1]}
    complete: {formation: grid6, path: "8", graph: complete, max_variance: [0.1, 0.1]}
  overrides: {}

fig29:
  title: "Grid of 6 on a straight line through obstacles: single vs two-leader following"
  groups:
    # the leader drives to the end point (position-speed): after swerving round a post it
    # comes back to its line, where a speed-time path would keep the new heading.
    # 40 m: about 50 s past the last post, time for the rear of the group to close up
    single: {formation: grid6, path: {builder: straight, length: 40.0, mode: position-speed},
             graph: {1: [0], 2: [0], 3: [2], 4: [2], 5: [4]}}
    two_leader: {formation: grid6, path: {builder: straight, length: 40.0, mode: position-speed},
                 graph: {1: [0], 2: [0], 3: [2, 1], 4: [2], 5: [4, 3]}}
  obstacles:                        # hexagonal posts across the 1 m wide group's lane (y in [-1, 0])
    - {ngon: {center: [7.0, -0.5], radius: 0.3, sides: 6}}
    - {ngon: {center: [13.0, 0.75], radius: 0.35, sides: 6}}
    - {ngon: {center: [13.0, -1.75], radius: 0.35, sides: 6}}
    - {ngon: {center: [18.0, -1.0], radius: 0.3, sides: 6}}
  obstacle_zone: [5.0, 19.0]        # x range (m) of the obstacle field, for the fig 17/18 reading
  noise: {sensing.robot.distance_variance: 0.001, sensing.robot.angle_variance: 0.001}
  overrides: {}

fig31:
  title: "Grid of 6 on the 8, communication on: four single-following sequences (fig 30)"
  groups:
    # A: nearest neighbour tree (fig 26 single), depth 3, every link 1 m
    A: {formation: grid6, path: "8", graph: {1: [0], 2: [0], 3: [2], 4: [2], 5: [4]}, max_variance: [0.1, 0.1],
        description: "nearest-neighbour tree: 1, 2 <- 0; 3, 4 <- 2; 5 <- 4"}
    # B: the longest chain, a snake through the grid, depth 5, every link 1 m
    B: {formation: grid6, path: "8", graph: {1: [0], 3: [1], 2: [3], 4: [2], 5: [4]}, max_variance: [0.1, 0.1],
        description: "snake chain: 0 -> 1 -> 3 -> 2 -> 4 -> 5"}
    # C: in between, depth 2 with one diagonal link
    C: {formation: grid6, path: "8", graph: {1: [0], 2: [0], 3: [0], 4: [2], 5: [3]}, max_variance: [0.1, 0.1],
        description: "two levels: 1, 2, 3 <- 0; 4 <- 2; 5 <- 3"}
    # D: the shallowest with far leaders. A star (all follow 0) is impossible here: robot 2
    # stands on the line of sight from 4 to 0 for good, so 4 would never see its leader.
    # 4 follows 1 and 5 follows 0 instead, across the grid's diagonals (2.24 m).
    D: {formation: grid6, path: "8", graph: {1: [0], 2: [0], 3: [0], 4: [1], 5: [0]}, max_variance: [0.1, 0.1],
        description: "shallow, far leaders: 1, 2, 3, 5 <- 0; 4 <- 1"}
  overrides: {}
