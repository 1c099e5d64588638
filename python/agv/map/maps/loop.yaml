# A cell for a fleet: a one-way loop that robots drive one after the other (clockwise seen from
# above the floor: +x along the top row of junctions, -x along the bottom), the four
# destination spurs off its top side, and off its bottom side the source spur and four parking
# spurs where idle robots wait. Spurs are two-way (a robot drives in, turns round, drives out)
# and 360-380 mm long, as on the default map: a robot stands about 90 mm short of a tape end
# (130 mm after a drop), so its body then clears a robot passing on the loop.
name: loop
tape_width_mm: 20
marker_spacing_mm: 280
marker_diameter_mm: 30
nodes:
  S: [500, -1080]     # source: the robot starts here facing +y, toward the loop
  Q0: [500, -700]
  J1: [140, -380]
  J2: [420, -380]
  J3: [700, -380]
  J4: [980, -380]
  Q1: [1000, -700]
  Q2: [750, -700]
  Q3: [250, -700]
  Q4: [0, -700]
  T1: [140, -20]      # terminals: the tape ends 20 mm before the marker row
  T2: [420, -20]
  T3: [700, -20]
  T4: [980, -20]
  P1: [1000, -1080]   # parking spurs
  P2: [750, -1080]
  P3: [250, -1080]
  P4: [0, -1080]
paths:
  # the loop, one way
  - {points: [J1, J2], one_way: true}
  - {points: [J2, J3], one_way: true}
  - {points: [J3, J4], one_way: true}
  - {points: [J4, [1250, -380], [1250, -700], Q1], corner_radius_mm: 150, one_way: true}
  - {points: [Q1, Q2], one_way: true}
  - {points: [Q2, Q0], one_way: true}
  - {points: [Q0, Q3], one_way: true}
  - {points: [Q3, Q4], one_way: true}
  - {points: [Q4, [-250, -700], [-250, -380], J1], corner_radius_mm: 150, one_way: true}
  # the spurs, both ways
  - {points: [J1, T1]}
  - {points: [J2, T2]}
  - {points: [J3, T3]}
  - {points: [J4, T4]}
  - {points: [Q0, S]}
  - {points: [Q1, P1]}
  - {points: [Q2, P2]}
  - {points: [Q3, P3]}
  - {points: [Q4, P4]}
source: S
destinations: {1: T1, 2: T2, 3: T3, 4: T4}
