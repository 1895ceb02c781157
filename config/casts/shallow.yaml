# The paper's shallow simulated cast (Figures 10-11): down to 5 m, then up with holds so the
# sensors can settle. Depth positive down, m; times in s.
start_depth: 0.0
segments:
  - {depth: 5.0, move_time: 15.0, hold_time: 5.0}
  - {depth: 3.0, move_time: 8.0, hold_time: 10.0}
  - {depth: 1.5, move_time: 6.0, hold_time: 10.0}
  - {depth: 0.0, move_time: 6.0}
