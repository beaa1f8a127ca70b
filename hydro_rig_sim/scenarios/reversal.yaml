# Out and back: stroke toward x = 0, close the BDCV mid-stroke, then reverse.
name: reversal
description: stroke, stop mid-stroke (u = 0), reverse (u = -1), hit the cap at x = L
duration: 3.0
initial_state:
  x: 0.2
prv_setpoint:
  interpolation: step
  points: [[0.0, 1.1e6]]
bdcv_command:
  interpolation: step
  points: [[0.0, 1.0], [0.5, 0.0], [1.0, -1.0]]
