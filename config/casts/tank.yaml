# The paper's tank profile (Section 3.2, 1.4 m tank): descend to 0.5 m, rise to and hold at
# 0.25 m, return to the surface. Depth positive down, m; times in s.
start_depth: 0.0
segments:
  - {depth: 0.5, move_time: 8.0, hold_time: 1.0}
  - {depth: 0.25, move_time: 4.0, hold_time: 10.0}
  - {depth: 0.0, move_time: 5.0}
