# A 3 x 3 grid at 0.8 m spacing (1.9 m wide), led from its front-left corner, knows none
# of the obstacles (the walls of the world excepted) and sees only as far as its 1 m
# obstacle sensors. Its straight line to the goal runs into a dead-end pocket (6 m wide,
# 5 m deep, open toward the start); beyond it a wall has one passage, 3.4 m wide, at
# y = 6. The group learns the pocket's walls as its robots come within sight of them
# (each follower reports what it sees to its leader), the leader replans on what it
# has learnt, turns round and leads the group out, waiting for its followers when they
# fall far behind (but not for slots that its turn put in a wall it knows), and finds
# the passage (docs/model.md, "Exploring"). Exploring, the followers place their slots
# in the group's frame (path.frame: auto, the default, docs/model.md, "The group's
# frame"), which keeps its place while the leader turns round in the pocket, so the
# leader then leads from the formation's far end. Knowing the map it arrives at
# 123.1 s; exploring, at 188.0 s (1.53 x; 184.8 s, 1.50 x, with --set
# robots.0.path.frame=leader), with no collision and no formation loss, every robot in
# its slot at the goal in the frame the group keeps (reversed: eq. 5.1's error, along
# the direction of motion, reads the shape turned round, 1.72 m).
schema_version: 1
name: goal_grid9_pocket
description: Grid of 9 explores an unknown map, backs out of a dead-end pocket and finds a passage (goal path)
simulation: {dt: 0.1, steps: 3000, seed: 0}
formation: {template: grid, rows: 3, cols: 3, spacing: 0.8}
follow: {template: nearest}
# a follower whose leaders a teammate's body hides (as when the grid turns round in the
# pocket) follows, after 0.3 s, the teammates it sees at the slots' difference
# (docs/model.md, "Events and repair"; on this map no follower is ever hidden)
controller: {repair_after: 0.3, repair_links: group}
robots:
  - id: 0
    path:
      goal: {to: [30.0, 0.0], speed: 0.3}
      known: none
world:
  bounds: [-4, -10, 34, 10]
  walls: true
  obstacles:
    # the pocket: two side walls and its back wall
    - polygon: [[8, 3], [13, 3], [13, 3.4], [8, 3.4]]
    - polygon: [[8, -3.4], [13, -3.4], [13, -3], [8, -3]]
    - polygon: [[12.6, -3], [13, -3], [13, 3], [12.6, 3]]
    # the wall across, its passage from y = 4.3 to y = 7.7
    - polygon: [[20, -10], [20.4, -10], [20.4, 4.3], [20, 4.3]]
    - polygon: [[20, 7.7], [20.4, 7.7], [20.4, 10], [20, 10]]
