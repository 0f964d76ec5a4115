# The field of goal_grid6_field, but the leader knows none of the 30 polygons: it
# learns each one, whole, when its nearest point comes within `sight` (4 m) of the
# leader, remembers it, and replans on the map it has learnt when the newly seen one
# cuts the rest of its plan (docs/model.md, "Replanning"). With 4 m of sight it has room
# to turn its group round what it learns; it reaches the goal about as soon as when it
# knows the whole map. With the default sight (sensing.obstacle.range, 1 m here) it
# learns an obstacle when the group's clearance (0.85 m) has almost run out, and the
# group mills in front of the polygons (an open problem, issue 21).
schema_version: 1
name: goal_grid6_explore
description: Grid of 6 crosses the field of 30 polygons knowing none of them (goal path)
simulation: {dt: 0.1, steps: 2000, seed: 7}
formation: {template: grid, rows: 3, cols: 2, spacing: 1.0}
follow: {template: nearest}
robots:
  - id: 0
    path:
      goal: {to: [40.0, 0.0], speed: 0.3}
      slow_down: {distance: 1.0, resume: 0.5, factor: 0.5}
      known: none   # it learns each polygon when it comes within sight
      sight: 4.0    # m: a mapping sensor that reaches farther than the 1 m obstacle sensor
world:
  bounds: [-3, -11, 43, 11]
  obstacles:
    - polygon: [[24.87, 7.18], [23.73, 7.97], [23.16, 7.32], [24.26, 6.32], [24.38, 6.37], [24.61, 6.53]]
    - polygon: [[5.82, 0.32], [5.15, 0.95], [4.46, 0.28], [4.46, 0.21], [4.67, -0.23], [5.73, -0.07]]
    - polygon: [[34.55, 7.94], [34.5, 7.96], [33.54, 7.03], [34.91, 6.95]]
    - polygon: [[5.89, 6.88], [5.89, 6.9], [5.71, 7.25], [4.92, 7.38], [4.75, 7.26], [5.22, 6.09]]
    - polygon: [[15.54, -5.17], [15.29, -5.26], [15.08, -6.04], [16.2, -5.95]]
    - polygon: [[29.38, 3.9], [29.13, 3.67], [29.22, 2.57], [30.61, 3.03]]
    - polygon: [[10.89, -7.74], [9.97, -8.02], [10.07, -8.41], [10.78, -8.53]]
    - polygon: [[23.57, 3.09], [23.27, 3.4], [22.46, 2.99], [22.63, 2.45], [22.64, 2.43], [23.6, 2.73]]
    - polygon: [[14.95, -0.56], [14.42, -0.34], [14.16, -0.98], [14.59, -1.21]]
    - polygon: [[8.61, -6.37], [8.14, -6.13], [8.03, -6.15], [7.85, -6.93], [8.43, -7.02], [8.59, -6.87]]
    - polygon: [[27.69, -0.86], [26.6, -0.59], [26.48, -1.16], [27.43, -1.51]]
    - polygon: [[35.8, -6.43], [35.13, -6.73], [35.16, -7.13], [35.61, -7.4], [36.05, -7.16]]
    - polygon: [[11.57, -6.46], [11.46, -6.38], [11.44, -6.37], [10.85, -6.71], [11.07, -7.12], [11.54, -7.07]]
    - polygon: [[18.11, 3.82], [17.51, 4.33], [16.43, 3.17], [16.85, 2.67], [17.39, 2.56]]
    - polygon: [[32.95, -1.96], [32.23, -1.69], [31.89, -2.19], [32.23, -2.73], [32.82, -2.63], [32.87, -2.58]]
    - polygon: [[16.44, 1.01], [15.74, 1.3], [15.81, 0.32], [15.89, 0.31], [16.01, 0.31], [16.16, 0.35]]
    - polygon: [[9.68, -3.4], [8.49, -3.66], [8.45, -3.71], [8.56, -4.73], [9.57, -4.95]]
    - polygon: [[32.44, -3.59], [30.98, -3.14], [30.95, -3.17], [31.32, -4.54], [31.46, -4.57], [31.54, -4.58]]
    - polygon: [[13.63, -3.33], [13.42, -3.11], [13.32, -3.07], [13.16, -3.06], [12.78, -3.41], [13.18, -3.95]]
    - polygon: [[19.97, -0.59], [19.88, -0.36], [19.59, -0.04], [18.26, -0.23], [18.13, -1.25], [19.97, -1.13]]
    - polygon: [[22.11, -4.87], [21.99, -4.79], [20.9, -5.64], [21.07, -5.94], [21.54, -6.18], [21.92, -6.12]]
    - polygon: [[10.89, 3.98], [10.39, 4.12], [10.29, 3.45], [10.88, 3.51], [10.95, 3.65]]
    - polygon: [[36.03, 4.54], [35.09, 3.89], [35.32, 3.46], [35.61, 3.32], [35.86, 3.32], [36.2, 3.49]]
    - polygon: [[13.9, 5.29], [13.83, 5.4], [13.75, 5.47], [12.86, 5.19], [13.4, 4.43], [13.86, 4.65]]
    - polygon: [[27.45, -5.41], [27.09, -4.93], [26.53, -5.03], [26.43, -5.76], [26.51, -5.86], [27.41, -5.69]]
    - polygon: [[30.78, 1.27], [30, 1.58], [29.78, 0.31], [30.22, 0.19]]
    - polygon: [[33.11, 8.06], [32.17, 8.21], [32.43, 7.33], [32.64, 7.3], [33.13, 7.73]]
    - polygon: [[7.07, 4.57], [6.69, 4.03], [6.72, 3.92], [7.63, 3.94], [7.65, 4.08]]
    - polygon: [[8.15, 0.98], [7.58, 0.83], [7.53, 0.47], [7.86, 0.18], [7.91, 0.17], [8.34, 0.43]]
    - polygon: [[15.94, -7.56], [15.48, -6.91], [14.32, -7.44], [14.3, -7.76], [15.24, -8.46], [15.93, -7.79]]
