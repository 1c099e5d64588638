# Default cell of the demo platform (docs/frames.md): cell frame in mm, origin at marker M0,
# x along the marker row the paths reach, y toward the far row; paths and source at y < 0.
# The cell frame's z axis points down into the floor (the remote camera looks down with u ~ x,
# v ~ y), so a heading that grows (from +x toward +y) is a physical right turn.
name: default
tape_width_mm: 20
marker_spacing_mm: 280
marker_diameter_mm: 30
nodes:
  S: [-420, -400]     # source: the robot starts here facing +x
  J1: [140, -400]
  J2: [420, -400]
  J3: [700, -400]
  T1: [140, -20]      # terminals: the tape ends 20 mm before the marker row
  T2: [420, -20]
  T3: [700, -20]
  T4: [980, -20]
paths:
  - {points: [S, J1]}
  - {points: [J1, J2]}
  - {points: [J2, J3]}
  - {points: [J3, [980, -400], T4], corner_radius_mm: 150}
  - {points: [J1, T1]}
  - {points: [J2, T2]}
  - {points: [J3, T3]}
source: S
destinations: {1: T1, 2: T2, 3: T3, 4: T4}
