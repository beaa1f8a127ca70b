# Repeated strokes both ways: the BDCV alternates +1 (toward x = 0, 11 bar) and -1 (toward
# x = L, 20 bar) every 1.5 s, so the piston hits both caps in every cycle (three cycles).
name: reversal_cycles
description: repeated strokes both ways, impacts at both caps
duration: 9.0
initial_state: {x: 0.2}
prv_setpoint:
  points: [[0.0, 1.1e6], [1.5, 2.0e6], [3.0, 1.1e6], [4.5, 2.0e6], [6.0, 1.1e6], [7.5, 2.0e6]]
bdcv_command:
  points: [[0.0, 1.0], [1.5, -1.0], [3.0, 1.0], [4.5, -1.0], [6.0, 1.0], [7.5, -1.0]]
