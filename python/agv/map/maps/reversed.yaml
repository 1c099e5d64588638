# Second cell: the trunk comes in from +x, so destination 4's branch comes first and the
# branches leave to the robot's left; longer branches and other junction spacing.
name: reversed
tape_width_mm: 20
marker_spacing_mm: 280
marker_diameter_mm: 30
nodes:
  S: [1560, -620]     # source: the robot starts here facing -x
  J4: [980, -620]
  J3: [700, -620]
  J2: [420, -620]
  T1: [140, -25]
  T2: [420, -25]
  T3: [700, -25]
  T4: [980, -25]
paths:
  - {points: [S, J4]}
  - {points: [J4, J3]}
  - {points: [J3, J2]}
  - {points: [J2, [140, -620], T1], corner_radius_mm: 180}
  - {points: [J4, T4]}
  - {points: [J3, T3]}
  - {points: [J2, T2]}
source: S
destinations: {1: T1, 2: T2, 3: T3, 4: T4}
