# The paper's deep simulated cast (Figures 12-13): down to 10 m and back up with holds. The
# moves are timed faster than the 1500 Hz limit allows at the design gain (peak 1.5 d / tf),
# so the limit binds between about 6 and 10 m as in the paper.
start_depth: 0.0
segments:
  - {depth: 10.0, move_time: 16.0, hold_time: 5.0}
  - {depth: 6.0, move_time: 6.0, hold_time: 10.0}
  - {depth: 3.0, move_time: 6.0, hold_time: 10.0}
  - {depth: 0.0, move_time: 6.0}
