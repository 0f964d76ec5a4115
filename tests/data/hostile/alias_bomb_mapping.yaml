# expect: expands to more than
schema_version: 1
description: &d0 {k0: 1, k1: 1, k2: 1, k3: 1}
x1: &d1 {k0: *d0, k1: *d0, k2: *d0, k3: *d0, k4: *d0, k5: *d0, k6: *d0, k7: *d0, k8: *d0, k9: *d0, k10: *d0, k11: *d0}
x2: &d2 {k0: *d1, k1: *d1, k2: *d1, k3: *d1, k4: *d1, k5: *d1, k6: *d1, k7: *d1, k8: *d1, k9: *d1, k10: *d1, k11: *d1}
x3: &d3 {k0: *d2, k1: *d2, k2: *d2, k3: *d2, k4: *d2, k5: *d2, k6: *d2, k7: *d2, k8: *d2, k9: *d2, k10: *d2, k11: *d2}
x4: &d4 {k0: *d3, k1: *d3, k2: *d3, k3: *d3, k4: *d3, k5: *d3, k6: *d3, k7: *d3, k8: *d3, k9: *d3, k10: *d3, k11: *d3}
x5: &d5 {k0: *d4, k1: *d4, k2: *d4, k3: *d4, k4: *d4, k5: *d4, k6: *d4, k7: *d4, k8: *d4, k9: *d4, k10: *d4, k11: *d4}
x6: &d6 {k0: *d5, k1: *d5, k2: *d5, k3: *d5, k4: *d5, k5: *d5, k6: *d5, k7: *d5, k8: *d5, k9: *d5, k10: *d5, k11: *d5}
x7: &d7 {k0: *d6, k1: *d6, k2: *d6, k3: *d6, k4: *d6, k5: *d6, k6: *d6, k7: *d6, k8: *d6, k9: *d6, k10: *d6, k11: *d6}
robots:
  - {id: 0, pose: [0, 0, 0], path: {mode: speed-time, segments: [{speed: 0.3, duration: 5}]}}
  - {id: 1, pose: [-1, 0, 0], follow: [{robot: 0, distance: 1, angle: 180}]}
